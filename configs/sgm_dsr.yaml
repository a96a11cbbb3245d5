# The embedded weights of the dsr stage (preset sgm+dsr): nets/stages/weights/dsr.safetensors.
# Trains the narrow self-reassembling module (K = 4 neighbours, U-Net width 8) to re-assemble
# the disparity of the sgm chain (computed on the fly for every crop, range [0, 64)) on the
# synthetic generator plus the `train` scenes of datasets/splits/preset_tuning.txt only (the
# held_out scenes are never read). Run from the repository root (README "Learned refinement
# after classical stages" has the timing and the export step):
#   build/bin/stereo train --config configs/sgm_dsr.yaml --out out/sgm_dsr --threads 2
#   build/bin/stereo export out/sgm_dsr/checkpoint_final.safetensors -o nets/stages/weights/dsr.safetensors
# The preset appends `> median(k=5)` (chosen on the train split, README).
# tests/hybrid/self_reassembly_train_test.cc reruns its first iterations and checks the loss.
model: "census > sgm(paths=8,p1=8,p2=77) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > dsr(nodes=4,width=8)"
max_disp: 64
seed: 1
iterations: 1500
batch_size: 2
crop: [256, 128]
augment: {color_jitter: 0.2}
optimizer: {lr: 0.002}
schedule: {type: multistep, milestones: [12], gamma: 0.3}
train_data:
  - synthetic: {count: 160, width: 320, height: 160, max_disparity: 48, seed: 1}
  - scenes: {path: ../shared/data, split_file: datasets/splits/preset_tuning.txt, split: train}
val_data:
  - synthetic: {count: 4, width: 256, height: 128, max_disparity: 48, seed: 9000}
val_crop: [256, 128]
val_interval: 500
checkpoint_interval: 500
log_interval: 1
