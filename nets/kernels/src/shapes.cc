// Shape arithmetic and validation shared by all kernels (PyTorch's output size formulas).
#include <string>

#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

int ConvOut(int in, int kernel, int stride, int pad, int dilation) {
  return (in + 2 * pad - dilation * (kernel - 1) - 1) / stride + 1;
}

int TransposedOut(int in, int kernel, int stride, int pad, int dilation, int output_padding) {
  return (in - 1) * stride - 2 * pad + dilation * (kernel - 1) + output_padding + 1;
}

// Appends "name=value (expected ...)" to *error when !ok; returns ok.
bool Expect(bool ok, const char* name, int value, const char* expected, std::string* error) {
  if (!ok && error) {
    *error = std::string(name) + "=" + std::to_string(value) + " (expected " + expected + ")";
  }
  return ok;
}

bool CheckCommon(int n, int c, int k, int groups, std::string* error) {
  return Expect(n >= 1, "n", n, ">= 1", error) && Expect(c >= 1, "c", c, ">= 1", error) &&
         Expect(k >= 1, "k", k, ">= 1", error) && Expect(groups >= 1, "groups", groups, ">= 1", error) &&
         Expect(c % groups == 0, "c", c, "a multiple of groups", error) &&
         Expect(k % groups == 0, "k", k, "a multiple of groups", error);
}

// One spatial dimension of a convolution: input, kernel, stride, pad, dilation.
bool CheckDim(const char* dim, int in, int kernel, int stride, int pad, int dilation, std::string* error) {
  const std::string d(dim);
  return Expect(in >= 1, d.c_str(), in, ">= 1", error) &&
         Expect(kernel >= 1, ("kernel " + d).c_str(), kernel, ">= 1", error) &&
         Expect(stride >= 1, ("stride_" + d).c_str(), stride, ">= 1", error) &&
         Expect(pad >= 0, ("pad_" + d).c_str(), pad, ">= 0", error) &&
         Expect(dilation >= 1, ("dilation_" + d).c_str(), dilation, ">= 1", error);
}

bool CheckConvOut(const char* dim, int in, int kernel, int stride, int pad, int dilation, std::string* error) {
  if (!CheckDim(dim, in, kernel, stride, pad, dilation, error)) return false;
  const int out = ConvOut(in, kernel, stride, pad, dilation);
  if (in + 2 * pad < dilation * (kernel - 1) + 1) {
    if (error) {
      *error = std::string("output ") + dim + " would be empty: input " + std::to_string(in) + " + 2*pad " +
               std::to_string(pad) + " < dilated kernel extent " + std::to_string(dilation * (kernel - 1) + 1);
    }
    return false;
  }
  return out >= 1;
}

}  // namespace

int Conv2dShape::out_h() const { return ConvOut(h, r, stride_h, pad_h, dilation_h); }
int Conv2dShape::out_w() const { return ConvOut(w, s, stride_w, pad_w, dilation_w); }
size_t Conv2dShape::InputSize() const { return size_t(n) * c * h * w; }
size_t Conv2dShape::WeightSize() const { return size_t(k) * (c / groups) * r * s; }
size_t Conv2dShape::OutputSize() const { return size_t(n) * k * out_h() * out_w(); }
bool Conv2dShape::IsValid(std::string* error) const {
  return CheckCommon(n, c, k, groups, error) &&
         CheckConvOut("h", h, r, stride_h, pad_h, dilation_h, error) &&
         CheckConvOut("w", w, s, stride_w, pad_w, dilation_w, error);
}

int Conv3dShape::out_d() const { return ConvOut(d, t, stride_d, pad_d, dilation_d); }
int Conv3dShape::out_h() const { return ConvOut(h, r, stride_h, pad_h, dilation_h); }
int Conv3dShape::out_w() const { return ConvOut(w, s, stride_w, pad_w, dilation_w); }
size_t Conv3dShape::InputSize() const { return size_t(n) * c * d * h * w; }
size_t Conv3dShape::WeightSize() const { return size_t(k) * (c / groups) * t * r * s; }
size_t Conv3dShape::OutputSize() const { return size_t(n) * k * out_d() * out_h() * out_w(); }
bool Conv3dShape::IsValid(std::string* error) const {
  return CheckCommon(n, c, k, groups, error) &&
         CheckConvOut("d", d, t, stride_d, pad_d, dilation_d, error) &&
         CheckConvOut("h", h, r, stride_h, pad_h, dilation_h, error) &&
         CheckConvOut("w", w, s, stride_w, pad_w, dilation_w, error);
}

Conv3dShape Conv3dShape::From2d(const Conv2dShape& s2) {
  Conv3dShape s3;
  s3.n = s2.n;
  s3.c = s2.c;
  s3.d = 1;
  s3.h = s2.h;
  s3.w = s2.w;
  s3.k = s2.k;
  s3.t = 1;
  s3.r = s2.r;
  s3.s = s2.s;
  s3.stride_h = s2.stride_h;
  s3.stride_w = s2.stride_w;
  s3.pad_h = s2.pad_h;
  s3.pad_w = s2.pad_w;
  s3.dilation_h = s2.dilation_h;
  s3.dilation_w = s2.dilation_w;
  s3.groups = s2.groups;
  return s3;
}

int ConvTranspose3dShape::out_d() const {
  return TransposedOut(d, t, stride_d, pad_d, dilation_d, output_padding_d);
}
int ConvTranspose3dShape::out_h() const {
  return TransposedOut(h, r, stride_h, pad_h, dilation_h, output_padding_h);
}
int ConvTranspose3dShape::out_w() const {
  return TransposedOut(w, s, stride_w, pad_w, dilation_w, output_padding_w);
}
size_t ConvTranspose3dShape::InputSize() const { return size_t(n) * c * d * h * w; }
size_t ConvTranspose3dShape::WeightSize() const { return size_t(c) * (k / groups) * t * r * s; }
size_t ConvTranspose3dShape::OutputSize() const { return size_t(n) * k * out_d() * out_h() * out_w(); }
bool ConvTranspose3dShape::IsValid(std::string* error) const {
  if (!CheckCommon(n, c, k, groups, error) || !CheckDim("d", d, t, stride_d, pad_d, dilation_d, error) ||
      !CheckDim("h", h, r, stride_h, pad_h, dilation_h, error) ||
      !CheckDim("w", w, s, stride_w, pad_w, dilation_w, error)) {
    return false;
  }
  // Stricter than PyTorch (which allows output_padding < max(stride, dilation)): with
  // output_padding < stride the adjoint convolution maps the output back to exactly our input size.
  const int op[3] = {output_padding_d, output_padding_h, output_padding_w};
  const int st[3] = {stride_d, stride_h, stride_w};
  const char* names[3] = {"output_padding_d", "output_padding_h", "output_padding_w"};
  for (int i = 0; i < 3; ++i) {
    if (!Expect(op[i] >= 0 && op[i] < st[i], names[i], op[i], "0 .. stride-1", error)) return false;
  }
  const int out[3] = {out_d(), out_h(), out_w()};
  const char* out_names[3] = {"output depth", "output height", "output width"};
  for (int i = 0; i < 3; ++i) {
    if (!Expect(out[i] >= 1, out_names[i], out[i], ">= 1; padding too large", error)) return false;
  }
  return true;
}

Conv3dShape ConvTranspose3dShape::AdjointConv() const {
  Conv3dShape a;
  a.n = n;
  a.c = k;
  a.d = out_d();
  a.h = out_h();
  a.w = out_w();
  a.k = c;
  a.t = t;
  a.r = r;
  a.s = s;
  a.stride_d = stride_d;
  a.stride_h = stride_h;
  a.stride_w = stride_w;
  a.pad_d = pad_d;
  a.pad_h = pad_h;
  a.pad_w = pad_w;
  a.dilation_d = dilation_d;
  a.dilation_h = dilation_h;
  a.dilation_w = dilation_w;
  a.groups = groups;
  return a;
}

double Conv3dFlops(const Conv3dShape& s) {
  return 2.0 * s.n * s.k * (s.c / s.groups) * s.t * s.r * s.s * double(s.out_d()) * s.out_h() * s.out_w();
}
double Conv2dFlops(const Conv2dShape& s) { return Conv3dFlops(Conv3dShape::From2d(s)); }
double ConvTranspose3dFlops(const ConvTranspose3dShape& s) { return Conv3dFlops(s.AdjointConv()); }

}  // namespace stereo::nn::kernels
