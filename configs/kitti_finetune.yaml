# The paper's KITTI fine-tune: from SceneFlow weights, 300 epochs, lr 1e-3 then 1e-4 after
# epoch 200, random 512x256 crops, colour jitter and an asymmetric right-image gain. Every 5th
# scene (sorted by name) of KITTI 2015 training is held out for validation.
model: "lac_gwcnet(lsp=full,refine=csr,weights=sceneflow.safetensors)"
max_disp: 192
seed: 0
epochs: 300
batch_size: 4
crop: [512, 256]
augment: {color_jitter: 0.2, asymmetric_gain: 0.1, vertical_flip: false}
optimizer: {lr: 0.001}
schedule: {type: multistep, milestones: [200], gamma: 0.1}
train_data:
  - scenes: {path: /data/kitti2015/training, split: train, val_every: 5}
val_data:
  - scenes: {path: /data/kitti2015/training, split: val, val_every: 5}
val_crop: [1232, 368]
val_interval: 1000
checkpoint_interval: 1000
log_interval: 10
