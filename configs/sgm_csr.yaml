# The embedded weights of the csr stage (preset sgm+csr): nets/stages/weights/csr.safetensors.
# Trains the narrow self-reassembling module (K = 4 neighbours, U-Net width 8) to re-assemble
# the Census + SGM distribution (softmax of -cost / 128, 64 levels, computed on the fly for every
# crop) with the smooth-L1 loss of the unimodal regression (LaC's cross-entropy term is left out:
# nets/train/src/self_reassembly_trainable.cc says why), on the synthetic generator plus the `train` scenes of
# datasets/splits/preset_tuning.txt only (the held_out scenes are never read). Run from the
# repository root (README "Learned refinement after classical stages"):
#   build/bin/stereo train --config configs/sgm_csr.yaml --out out/sgm_csr --threads 2
#   build/bin/stereo export out/sgm_csr/checkpoint_final.safetensors -o nets/stages/weights/csr.safetensors
# The preset appends `> regress` (window 5, the regression the loss uses).
# tests/hybrid/self_reassembly_train_test.cc reruns its first iterations and checks the loss.
model: "census > sgm(paths=8,p1=8,p2=77) > to_logits(t=128) > csr(nodes=4,width=8)"
max_disp: 64
seed: 1
iterations: 800
batch_size: 2
crop: [256, 128]
augment: {color_jitter: 0.2}
optimizer: {lr: 0.002}
schedule: {type: multistep, milestones: [6], gamma: 0.3}
train_data:
  - synthetic: {count: 160, width: 320, height: 160, max_disparity: 48, seed: 1}
  - scenes: {path: ../shared/data, split_file: datasets/splits/preset_tuning.txt, split: train}
val_data:
  - synthetic: {count: 4, width: 256, height: 128, max_disparity: 48, seed: 9000}
val_crop: [256, 128]
val_interval: 200
checkpoint_interval: 200
log_interval: 1
