// Perturbations of the right image for the robustness study (see ablate.h).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "stereo/ablate/ablate.h"
#include "stereo/base/error.h"

namespace stereo::ablate {
namespace {

struct Form {
  const char* name;
  Perturbation::Kind kind;
  size_t min_params, max_params;
  const char* usage;
};

const Form kForms[] = {
    {"illum", Perturbation::Kind::kIllumination, 1, 1, "illum(s): scale the Y channel by s > 0"},
    {"color", Perturbation::Kind::kColor, 3, 3, "color(b,g,r): add b, g, r to the channels"},
    {"gain", Perturbation::Kind::kGain, 1, 1, "gain(g): multiply by g > 0"},
    {"gamma", Perturbation::Kind::kGamma, 1, 1, "gamma(g): 255 * (I/255)^g, g > 0"},
    {"noise", Perturbation::Kind::kNoise, 1, 1, "noise(sigma): Gaussian noise, sigma >= 0"},
    {"haze", Perturbation::Kind::kHaze, 1, 2, "haze(a[,airlight]): I * (1 - a) + airlight * a, a in [0, 1]"},
};

std::string FormatNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", v);
  return buffer;
}

}  // namespace

Perturbation ParsePerturbation(const std::string& text) {
  Perturbation p;
  if (text == "none" || text.empty()) {
    p.label = "none";
    return p;
  }
  const size_t open = text.find('(');
  const std::string name = text.substr(0, open);
  const Form* form = nullptr;
  for (const Form& f : kForms) {
    if (name == f.name) form = &f;
  }
  std::string known = "none";
  for (const Form& f : kForms) known += std::string(", ") + f.usage;
  if (form == nullptr) {
    throw InvalidArgument("perturbation '" + text + "': unknown kind '" + name + "' (expected " + known + ")");
  }
  if (open == std::string::npos || text.back() != ')') {
    throw InvalidArgument("perturbation '" + text + "': expected " + form->usage);
  }
  const std::string inner = text.substr(open + 1, text.size() - open - 2);
  size_t start = 0;
  while (start <= inner.size()) {
    const size_t comma = std::min(inner.find(',', start), inner.size());
    const std::string item = inner.substr(start, comma - start);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) {
      throw InvalidArgument("perturbation '" + text + "': '" + item + "' is not a number (" + form->usage + ")");
    }
    p.params.push_back(v);
    start = comma + 1;
  }
  if (p.params.size() < form->min_params || p.params.size() > form->max_params) {
    throw InvalidArgument("perturbation '" + text + "': wrong number of values; expected " + form->usage);
  }
  p.kind = form->kind;
  const double a = p.params[0];
  const bool bad = (p.kind == Perturbation::Kind::kIllumination || p.kind == Perturbation::Kind::kGain ||
                    p.kind == Perturbation::Kind::kGamma) ? !(a > 0)
                   : p.kind == Perturbation::Kind::kNoise ? !(a >= 0)
                   : p.kind == Perturbation::Kind::kHaze  ? !(a >= 0 && a <= 1)
                                                          : false;
  if (bad) throw InvalidArgument("perturbation '" + text + "': value out of range; expected " + form->usage);
  p.label = name + "(";
  for (size_t i = 0; i < p.params.size(); ++i) p.label += (i ? "," : "") + FormatNumber(p.params[i]);
  p.label += ")";
  return p;
}

Image Perturb(const Image& image, const Perturbation& p, uint64_t seed) {
  if (p.kind == Perturbation::Kind::kNone) return image;
  Image out = image;
  out.pixels = image.pixels.clone();
  const int channels = out.channels();
  const int n = out.pixels.cols * channels;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal(0.0f, p.kind == Perturbation::Kind::kNoise ? static_cast<float>(p.params[0]) : 1.0f);
  for (int y = 0; y < out.pixels.rows; ++y) {
    float* row = out.pixels.ptr<float>(y);
    for (int i = 0; i < n; i += channels) {
      float* px = row + i;
      switch (p.kind) {
        case Perturbation::Kind::kIllumination: {
          const float s = static_cast<float>(p.params[0]);
          if (channels == 1) {
            px[0] *= s;
          } else {  // BGR: Y' = 0.299 R + 0.587 G + 0.114 B; keep the chroma differences
            const float luma = 0.114f * px[0] + 0.587f * px[1] + 0.299f * px[2];
            const float shift = luma * (s - 1.0f);
            for (int c = 0; c < 3; ++c) px[c] += shift;
          }
          break;
        }
        case Perturbation::Kind::kColor:
          if (channels == 1) {
            px[0] += static_cast<float>((p.params[0] + p.params[1] + p.params[2]) / 3.0);
          } else {
            for (int c = 0; c < 3; ++c) px[c] += static_cast<float>(p.params[c]);
          }
          break;
        case Perturbation::Kind::kGain:
          for (int c = 0; c < channels; ++c) px[c] *= static_cast<float>(p.params[0]);
          break;
        case Perturbation::Kind::kGamma:
          for (int c = 0; c < channels; ++c) {
            px[c] = 255.0f * std::pow(std::max(px[c], 0.0f) / 255.0f, static_cast<float>(p.params[0]));
          }
          break;
        case Perturbation::Kind::kNoise:
          for (int c = 0; c < channels; ++c) px[c] += normal(rng);
          break;
        case Perturbation::Kind::kHaze: {
          const float a = static_cast<float>(p.params[0]);
          const float air = p.params.size() > 1 ? static_cast<float>(p.params[1]) : 255.0f;
          for (int c = 0; c < channels; ++c) px[c] = px[c] * (1.0f - a) + air * a;
          break;
        }
        case Perturbation::Kind::kNone:
          break;
      }
      for (int c = 0; c < channels; ++c) px[c] = std::clamp(px[c], 0.0f, 255.0f);
    }
  }
  return out;
}

}  // namespace stereo::ablate
