# Runs on a 2-core machine in minutes: LaC-GwcNet (LSP + CSR) with a 32-disparity range on
# 128x64 crops of synthetic pairs plus the SceneFlow frame of ../shared/data, validated on
# held-out synthetic pairs. Run from the repository root:
#   build/bin/stereo train --config configs/small.yaml --out out/small
model: "lac_gwcnet(lsp=full,refine=csr)"
max_disp: 32
seed: 1
iterations: 100
batch_size: 2
crop: [128, 64]
augment: {color_jitter: 0.1, asymmetric_gain: 0.05}
optimizer: {lr: 0.001}
schedule: {type: multistep, milestones: [8], gamma: 0.5}
train_data:
  - synthetic: {count: 48, width: 192, height: 96, max_disparity: 28, seed: 1}
  - scenes: {path: ../shared/data/sceneflow, include: [A-0032-0006]}
val_data:
  - synthetic: {count: 4, width: 128, height: 64, max_disparity: 28, seed: 5000}
val_crop: [128, 64]
val_interval: 25
checkpoint_interval: 50
log_interval: 1
