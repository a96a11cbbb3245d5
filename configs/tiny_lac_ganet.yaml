# LaC + GA-Net-deep overfitting one synthetic pair on a 2-core machine in a few minutes: a
# 12-disparity range (13 bins), 96x48 crops (GA-Net needs multiples of 48), no augmentation.
# tests/train/train_loop_test.cc runs its first iterations and checks the loss falls. Run from
# the repository root:
#   build/bin/stereo train --config configs/tiny_lac_ganet.yaml --out out/tiny_lac_ganet
# For GA-Net-deep alone, set model: "ganet_deep".
model: "lac_ganet"
max_disp: 12
seed: 3
iterations: 30
batch_size: 1
crop: [96, 48]
optimizer: {lr: 0.001}
train_data:
  - synthetic: {count: 1, width: 96, height: 48, max_disparity: 10, seed: 7}
val_data:
  - synthetic: {count: 1, width: 96, height: 48, max_disparity: 10, seed: 7}
val_crop: [96, 48]
val_interval: 30
log_interval: 1
