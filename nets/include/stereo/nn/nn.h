// stereo::nn — the from-scratch CNN engine behind the learned stages (LaC, AAAI 2022).
//
// Headers, from the bottom up:
//   tensor.h       Tensor (F32 / F64 / I64, up to 5-D, contiguous, pooled storage), Rng
//   autograd.h     NoGradGuard, RecordOp (how an op attaches its backward rule)
//   ops.h          every differentiable op: arithmetic, reductions, softmax, shape ops, convs,
//                  batch norm, resampling, grid_sample, cost volumes, LSP affinities, losses
//   grad_check.h   finite-difference gradient checker
//   module.h       Module / Sequential: dotted PyTorch names, state dicts, train/eval
//   layers.h       Conv2d, Conv3d, ConvTranspose3d, BatchNorm2d/3d, ReLU, LeakyReLU
//   safetensors.h  validated safetensors reader / atomic writer
//   optim.h        SGD, Adam, LR schedules, parameter groups, checkpoints
//
// A training step:
//   Rng rng(42);
//   MyNet net(&rng);                                   // a Module subclass
//   Adam adam({{net.Parameters()}}, AdamOptions{});
//   net.Train();
//   adam.ZeroGrad();
//   Tensor loss = MaskedSmoothL1(net.Forward(x), target, mask);
//   loss.Backward();
//   adam.Step();
// Inference with official weights:
//   LoadStateDictOptions load;
//   load.strip_prefix = "module.";                     // DataParallel checkpoints
//   net.LoadSafetensors("lac.safetensors", load);      // throws listing every bad key
//   net.Eval();
//   NoGradGuard no_grad;
//   Tensor disparity = net.Forward(x);
//
// Determinism: all parallel loops go through stereo::ParallelFor with fixed grains and every
// reduction has a fixed order, so a seed gives the same numbers for any thread count.
#pragma once

#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/layers.h"
#include "stereo/nn/module.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/optim.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/tensor.h"
