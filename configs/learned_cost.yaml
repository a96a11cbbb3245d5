# The embedded weights of the learned_cost stage (preset `hybrid`): nets/stages/weights/
# learned_cost.safetensors. Trains the 4-layer, 64-channel descriptor network with LSP at
# dilations 1 and 2 on the synthetic generator plus the `train` scenes of
# datasets/splits/preset_tuning.txt only (the held_out scenes are never read). Run from the
# repository root (README "Hybrid pipelines" has the timing and the export step):
#   build/bin/stereo train --config configs/learned_cost.yaml --out out/learned_cost --threads 2
#   build/bin/stereo export out/learned_cost/checkpoint_final.safetensors \
#       -o nets/stages/weights/learned_cost.safetensors
# tests/hybrid/learned_cost_train_test.cc reruns its first iterations and checks the loss.
model: "learned_cost(layers=4,channels=64,dilations=\"1,2\")"
max_disp: 64
seed: 1
iterations: 300
batch_size: 2
crop: [192, 96]
augment: {color_jitter: 0.2, asymmetric_gain: 0.1}
optimizer: {lr: 0.001}
schedule: {type: multistep, milestones: [5], gamma: 0.3}
loss: {margin: 0.2}
train_data:
  - synthetic: {count: 160, width: 256, height: 128, max_disparity: 48, seed: 1}
  - scenes: {path: ../shared/data, split_file: datasets/splits/preset_tuning.txt, split: train}
val_data:
  - synthetic: {count: 4, width: 192, height: 96, max_disparity: 48, seed: 9000}
val_crop: [192, 96]
val_interval: 100
checkpoint_interval: 100
log_interval: 1
