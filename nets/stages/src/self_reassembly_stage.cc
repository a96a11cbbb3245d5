#include "stereo/nn/stages/self_reassembly_stage.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/frame_bridge.h"

namespace stereo::nn {
namespace {

// 1 x C x H x W -> 1 x C x Hp x Wp, the last row and column repeated (a zero border would read
// as disparity 0, or as a flat distribution, to the neighbours sampled near the edge).
Tensor PadEdge(const Tensor& t, int64_t hp, int64_t wp) {
  const int64_t c = t.size(1), h = t.size(2), w = t.size(3);
  if (h == hp && w == wp) return t;
  Tensor out = Tensor::Empty({1, c, hp, wp});
  const float* src = t.data<float>();
  float* dst = out.data<float>();
  ParallelFor(0, static_cast<int>(c), 1, [&](int c0, int c1) {
    for (int64_t k = c0; k < c1; ++k)
      for (int64_t y = 0; y < hp; ++y) {
        const float* s = src + (k * h + std::min(y, h - 1)) * w;
        float* d = dst + (k * hp + y) * wp;
        std::memcpy(d, s, static_cast<size_t>(w) * sizeof(float));
        std::fill(d + w, d + wp, s[w - 1]);
      }
  });
  return out;
}

// The top-left 1 x C x h x w of a 1 x C x Hp x Wp tensor.
Tensor CropTopLeft(const Tensor& t, int64_t h, int64_t w) {
  if (t.size(2) == h && t.size(3) == w) return t;
  return t.Narrow(2, 0, h).Narrow(3, 0, w);
}

const std::string& EmbeddedWeights(ReassemblyTarget target) {
  return target == ReassemblyTarget::kDisparity ? EmbeddedDsrWeights() : EmbeddedCsrWeights();
}

}  // namespace

OptionsSchema<SelfReassemblyStageOptions> SelfReassemblyStageOptions::Schema() {
  using O = SelfReassemblyStageOptions;
  return OptionsSchema<O>()
      .Int("nodes", &O::nodes, "neighbours per pixel K (must match the weights)").Range(1, 16)
      .Int("width", &O::width, "U-Net base width b, features 2b (official 32; must match the weights)").Range(2, 32)
      .String("weights", &O::weights, "safetensors weights (empty: the embedded default; --weights fills it)");
}

refine::SelfReassemblyOptions SelfReassemblyStageOptions::ToModuleOptions() const {
  refine::SelfReassemblyOptions o;
  o.nodes = nodes;
  o.unet_channels = width;
  o.feature_channels = 2 * width;
  return o;
}

const char* ReassemblyStageName(ReassemblyTarget target) {
  return target == ReassemblyTarget::kDisparity ? "dsr" : "csr";
}

std::unique_ptr<refine::SelfReassembly> LoadSelfReassembly(ReassemblyTarget target,
                                                           const SelfReassemblyStageOptions& options) {
  const std::string stage = ReassemblyStageName(target);
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(stage + ": " + error);
  SafetensorsContent content;
  std::string source = options.weights;
  if (options.weights.empty()) {
    source = "<embedded>";
    if (EmbeddedWeights(target).empty()) {
      throw InvalidArgument(stage + ": this build has no embedded weights; pass weights=FILE or --weights FILE");
    }
    content = ParseSafetensors(EmbeddedWeights(target), source);
  } else {
    content = ReadSafetensors(options.weights);
  }
  Rng rng(0);
  auto module = std::make_unique<refine::SelfReassembly>(options.ToModuleOptions(), &rng);
  const std::string config = stage + "(nodes=" + std::to_string(options.nodes) + ",width=" +
                             std::to_string(options.width) + ")";
  LoadStateDictReport report;
  try {
    report = module->LoadStateDict(content.tensors);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(stage + ": weights '" + source + "' do not fit " + config + ": " + e.what());
  }
  if (!report.ok()) throw InvalidArgument(stage + ": weights '" + source + "' do not fit " + config + ": " + report.ToString());
  module->Eval();
  return module;
}

Tensor ReassemblyValue(ReassemblyTarget target, const StereoFrame& frame) {
  const int width = frame.left.width(), height = frame.left.height();
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (target == ReassemblyTarget::kDisparity) {
    const DisparityMap& d = frame.disparity;
    if (d.empty() || d.width() != width || d.height() != height) {
      throw InvalidArgument("dsr: needs a disparity map of the image's size " + size + " (got " +
                            (d.empty() ? std::string("none") : std::to_string(d.width()) + "x" + std::to_string(d.height())) +
                            ")");
    }
    Tensor out = Tensor::Empty({1, 1, height, width});
    float* dst = out.data<float>();
    ParallelFor(0, height, 8, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        const float* row = d.values.ptr<float>(y);
        float* o = dst + static_cast<size_t>(y) * width;
        // Nearest valid pixel of the row: a left-to-right pass, then right-to-left for the gaps
        // at the start, each taking the closer of the two.
        std::vector<int> left(width, -1);
        int last = -1;
        for (int x = 0; x < width; ++x) {
          if (std::isfinite(row[x])) last = x;
          left[x] = last;
        }
        int next = -1;
        for (int x = width - 1; x >= 0; --x) {
          if (std::isfinite(row[x])) next = x;
          int src = left[x];
          if (src < 0 || (next >= 0 && next - x < x - src)) src = next;
          o[x] = src < 0 ? 0.0f : row[src];
        }
      }
    });
    return out;
  }
  const CostVolume& cost = frame.cost;
  if (cost.empty() || cost.width() != width || cost.height() != height) {
    throw InvalidArgument("csr: needs a logits volume of the image's size " + size + " (run to_logits first)");
  }
  if (cost.type() != CostType::kF32 || cost.polarity() != Polarity::kSimilarity) {
    throw InvalidArgument(std::string("csr: expected a float32 logits volume (run to_logits first), got ") +
                          CostTypeName(cost.type()) + (cost.polarity() == Polarity::kCost ? " costs" : " similarities"));
  }
  const int levels = cost.num_disparities();
  Tensor out = Tensor::Empty({1, levels, height, width});
  float* dst = out.data<float>();
  const size_t plane = static_cast<size_t>(width) * height;
  ParallelFor(0, height, 4, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < width; ++x) {
        const float* l = cost.pixel<float>(y, x);
        for (int k = 0; k < levels; ++k) dst[k * plane + static_cast<size_t>(y) * width + x] = l[k];
      }
  });
  // Checked serially so that the message names the same element for any thread count.
  const float* end = dst + plane * levels;
  const float* begin = dst;
  const float* bad = std::find_if(begin, end, [](float v) { return !std::isfinite(v); });
  if (bad != end) {
    const size_t i = static_cast<size_t>(bad - begin), p = i % plane;
    throw InvalidArgument("csr: the logits volume has a non-finite value at x=" + std::to_string(p % width) +
                          ", y=" + std::to_string(p / width) + ", level " + std::to_string(i / plane));
  }
  return out;
}

Tensor Reassemble(refine::SelfReassembly& module, const Tensor& value, bool sampling, StereoFrame* frame) {
  NoGradGuard no_grad;
  const int64_t h = frame->left.height(), w = frame->left.width();
  const int64_t hp = (h + 15) / 16 * 16, wp = (w + 15) / 16 * 16;
  const Tensor image = PadEdge(ImageToNetworkInput(frame->left), hp, wp);
  refine::Reassembled r = module.Forward(image, PadEdge(value, hp, wp));
  if (sampling) WriteSampling(r.offset, r.modulation, frame);
  return CropTopLeft(r.value, h, w);
}

FieldSet SelfReassemblyStage::inputs() const {
  return target_ == ReassemblyTarget::kDisparity ? kFieldDisparity : kFieldCost;
}

FieldSet SelfReassemblyStage::outputs() const {
  return target_ == ReassemblyTarget::kDisparity ? kFieldDisparity : kFieldCost;
}

refine::SelfReassembly& SelfReassemblyStage::Module() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (module_ == nullptr) module_ = LoadSelfReassembly(target_, options_);
  return *module_;
}

void SelfReassemblyStage::Run(const Context& context, StereoFrame* frame) const {
  const std::string stage = ReassemblyStageName(target_);
  const int width = frame->left.width(), height = frame->left.height();
  const size_t pixels = static_cast<size_t>((width + 15) / 16 * 16) * ((height + 15) / 16 * 16);
  const size_t levels = target_ == ReassemblyTarget::kDisparity ? 1 : static_cast<size_t>(frame->num_disparities());
  // Peak: the padded value and its re-assembled copy, plus a few U-Net activations of 4b channels.
  const std::string what = stage + " value and U-Net activations at " + std::to_string(width) + "x" +
                           std::to_string(height);
  CheckMemoryBudget(context, pixels * sizeof(float) * (3 * levels + 8 * static_cast<size_t>(options_.width)), what);
  MemoryBudgetOptions budget;
  budget.max_bytes = context.max_memory_bytes;
  budget.what = what;
  ScopedMemoryBudget scope(budget);
  const Tensor value = ReassemblyValue(target_, *frame);  // input mistakes before the weights load
  refine::SelfReassembly& module = Module();
  std::lock_guard<std::mutex> lock(mutex_);  // one inference at a time per stage
  if (context.progress) context.progress(0.1);
  const Tensor out = Reassemble(module, value, context.keep_sampling, frame);
  if (target_ == ReassemblyTarget::kDisparity) {
    const float* src = out.data<float>();
    cv::Mat values(height, width, CV_32FC1);
    for (int y = 0; y < height; ++y) {
      const float* in = frame->disparity.values.ptr<float>(y);
      float* o = values.ptr<float>(y);
      for (int x = 0; x < width; ++x) o[x] = std::isfinite(in[x]) ? src[static_cast<size_t>(y) * width + x] : in[x];
    }
    frame->disparity.values = values;
    frame->disparity.confidence = cv::Mat();  // the input's confidence no longer describes it
  } else {
    CostVolume& cost = frame->cost;
    const int d = cost.num_disparities();
    const size_t plane = static_cast<size_t>(width) * height;
    const float* src = out.data<float>();
    ParallelFor(0, height, 4, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y)
        for (int x = 0; x < width; ++x) {
          float* l = cost.pixel<float>(y, x);
          for (int k = 0; k < d; ++k) l[k] = src[k * plane + static_cast<size_t>(y) * width + x];
        }
    });
  }
  if (context.progress) context.progress(1.0);
}

}  // namespace stereo::nn
