# The paper's SceneFlow schedule (LaC-GwcNet: LSP + CSR, unimodal loss): Adam (0.9, 0.999),
# lr 1e-3 for 10 epochs, random 512x256 crops, batch 4 (the official train.py: --batch_size 4,
# --epoch 10, adjust_learning_rate keeps 1e-3 for epochs 1..10). Point path at the official
# SceneFlow tree (frames_cleanpass + disparity); TEST scenes are held out by the filters.
model: "lac_gwcnet(lsp=full,refine=csr,n=2,unimodal=true)"
max_disp: 192
seed: 0
epochs: 10
batch_size: 4
accumulation: 1
crop: [512, 256]
optimizer: {lr: 0.001, beta1: 0.9, beta2: 0.999}
schedule: {type: constant}
loss: {head_weights: [0.5, 0.7, 1.0], refined_weight: 1.0, mu: 0.1, laplace_scale: 2.0}
train_data:
  - scenes: {path: /data/SceneFlow, exclude: [TEST]}
val_data:
  - scenes: {path: /data/SceneFlow, include: [TEST]}
val_crop: [960, 528]
val_interval: 5000
checkpoint_interval: 2000
log_interval: 20
