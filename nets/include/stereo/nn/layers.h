// Standard layers as Modules, with PyTorch parameter names, shapes and default initialisation
// (weights and biases ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)), as kaiming_uniform(a = sqrt(5))).
#pragma once

#include <array>
#include <string>

#include "stereo/nn/module.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {

struct Conv2dOptions {
  int in_channels = 1;               // >= 1, divisible by groups
  int out_channels = 1;              // >= 1, divisible by groups
  std::array<int, 2> kernel{3, 3};   // (h, w), >= 1
  std::array<int, 2> stride{1, 1};   // >= 1
  std::array<int, 2> padding{0, 0};  // >= 0
  std::array<int, 2> dilation{1, 1}; // >= 1
  int groups = 1;                    // >= 1
  bool bias = true;                  // adds "bias" [out_channels]
  bool IsValid(std::string* error) const;
};

struct Conv3dOptions {
  int in_channels = 1;
  int out_channels = 1;
  std::array<int, 3> kernel{3, 3, 3};  // (d, h, w)
  std::array<int, 3> stride{1, 1, 1};
  std::array<int, 3> padding{0, 0, 0};
  std::array<int, 3> dilation{1, 1, 1};
  int groups = 1;
  bool bias = true;
  bool IsValid(std::string* error) const;
};

struct ConvTranspose3dOptions {
  int in_channels = 1;
  int out_channels = 1;
  std::array<int, 3> kernel{3, 3, 3};
  std::array<int, 3> stride{1, 1, 1};
  std::array<int, 3> padding{0, 0, 0};
  std::array<int, 3> output_padding{0, 0, 0};  // 0 .. stride - 1
  std::array<int, 3> dilation{1, 1, 1};
  int groups = 1;
  bool bias = true;
  bool IsValid(std::string* error) const;
};

struct BatchNormOptions {
  int num_features = 1;    // channels, >= 1
  double eps = 1e-5;       // > 0
  double momentum = 0.1;   // running-stat update factor, 0..1
  bool affine = true;      // "weight" (ones) and "bias" (zeros)
  bool track_running_stats = true;  // "running_mean", "running_var", "num_batches_tracked" (I64 [])
  bool IsValid(std::string* error) const;
};

namespace layers {

class Conv2d : public Module {
 public:
  Conv2d(const Conv2dOptions& options, Rng* rng);  // throws InvalidArgument on invalid options
  Tensor Forward(const Tensor& x) override;
  Tensor weight() const { return weight_; }
  Tensor bias() const { return bias_; }

 private:
  Conv2dOptions options_;
  Tensor weight_, bias_;
};

class Conv3d : public Module {
 public:
  Conv3d(const Conv3dOptions& options, Rng* rng);
  Tensor Forward(const Tensor& x) override;
  Tensor weight() const { return weight_; }

 private:
  Conv3dOptions options_;
  Tensor weight_, bias_;
};

class ConvTranspose3d : public Module {
 public:
  ConvTranspose3d(const ConvTranspose3dOptions& options, Rng* rng);
  Tensor Forward(const Tensor& x) override;

 private:
  ConvTranspose3dOptions options_;
  Tensor weight_, bias_;
};

// BatchNorm2d and BatchNorm3d differ only in the input rank they accept.
class BatchNorm : public Module {
 public:
  BatchNorm(const BatchNormOptions& options, int input_dims);
  Tensor Forward(const Tensor& x) override;
  Tensor ForwardConsuming(Tensor x) override;  // in place in NoGrad eval (nn::BatchNorm(Tensor&&))

 private:
  BatchNormOptions options_;
  int input_dims_;
  Tensor weight_, bias_, running_mean_, running_var_, num_batches_tracked_;
};

class BatchNorm2d : public BatchNorm {
 public:
  explicit BatchNorm2d(const BatchNormOptions& options) : BatchNorm(options, 4) {}
};

class BatchNorm3d : public BatchNorm {
 public:
  explicit BatchNorm3d(const BatchNormOptions& options) : BatchNorm(options, 5) {}
};

class ReLU : public Module {
 public:
  Tensor Forward(const Tensor& x) override { return Relu(x); }
  Tensor ForwardConsuming(Tensor x) override { return Relu(std::move(x)); }
};

class LeakyReLU : public Module {
 public:
  explicit LeakyReLU(double negative_slope = 0.01) : slope_(negative_slope) {}
  Tensor Forward(const Tensor& x) override { return LeakyRelu(x, slope_); }

 private:
  double slope_;
};

}  // namespace layers
}  // namespace stereo::nn
