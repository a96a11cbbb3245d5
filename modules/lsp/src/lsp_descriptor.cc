// LSP cost, part 1: options, feature maps and descriptors.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/lsp/lsp_cost.h"
#include "lsp_internal.h"

namespace stereo::lsp {
namespace {

using internal::kRowGrain;

inline int Clamp(int v, int hi) { return v < 0 ? 0 : (v > hi ? hi : v); }

// Mean over the (2r+1)^2 window with replicate border: column sums then row sums, in double.
cv::Mat BoxMean(const cv::Mat& src, int r) {
  const int w = src.cols, h = src.rows;
  cv::Mat col_sum(h, w, CV_64FC1), out(h, w, CV_32FC1);
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      double* dst = col_sum.ptr<double>(y);
      std::fill(dst, dst + w, 0.0);
      for (int dy = -r; dy <= r; ++dy) {
        const float* s = src.ptr<float>(Clamp(y + dy, h - 1));
        for (int x = 0; x < w; ++x) dst[x] += s[x];
      }
    }
  });
  const double count = static_cast<double>(2 * r + 1) * (2 * r + 1);
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const double* s = col_sum.ptr<double>(y);
      float* dst = out.ptr<float>(y);
      for (int x = 0; x < w; ++x) {
        double sum = 0.0;
        for (int dx = -r; dx <= r; ++dx) sum += s[Clamp(x + dx, w - 1)];
        dst[x] = static_cast<float>(sum / count);
      }
    }
  });
  return out;
}

}  // namespace

std::vector<int> LspCostOptions::DilationList() const {
  std::vector<int> out;
  std::string item;
  auto flush = [&]() {
    if (item.empty()) throw InvalidArgument("dilations: empty entry in '" + dilations + "'");
    for (char c : item) {
      if (c < '0' || c > '9') throw InvalidArgument("dilations: '" + item + "' in '" + dilations + "' is not a whole number");
    }
    if (item.size() > 3) throw InvalidArgument("dilations: '" + item + "' is too large (1..32)");
    out.push_back(std::stoi(item));
    item.clear();
  };
  for (char c : dilations) {
    if (c == ':' || c == '/' || c == ',') {
      flush();
    } else {
      item += c;
    }
  }
  flush();
  return out;
}

int LspCostOptions::descriptor_length() const {
  return (kernel * kernel - 1) * static_cast<int>(DilationList().size());
}

bool LspCostOptions::IsValid(std::string* error) const { return Schema().Check(*this, error) && ListRulesHold(error); }

bool LspCostOptions::ListRulesHold(std::string* error) const {
  std::vector<int> list;
  try {
    list = DilationList();
  } catch (const Error& e) {
    *error = e.what();
    return false;
  }
  if (list.empty() || list.size() > 8) {
    *error = "dilations must list 1..8 values, got " + std::to_string(list.size());
    return false;
  }
  for (int d : list) {
    if (d < 1 || d > 32) {
      *error = "each dilation must be in 1..32, got " + std::to_string(d) + " in '" + dilations + "'";
      return false;
    }
  }
  if (metric == LspMetric::kHamming && descriptor_length() > 128) {
    *error = "metric=hamming needs at most 128 descriptor entries, got (k*k-1)*dilations = " +
             std::to_string(descriptor_length());
    return false;
  }
  return true;
}

OptionsSchema<LspCostOptions> LspCostOptions::Schema() {
  return OptionsSchema<LspCostOptions>()
      .Choice<LspFeatures>("features", &LspCostOptions::features,
                           {{"gray", LspFeatures::kGray}, {"color", LspFeatures::kColor}, {"raw", LspFeatures::kRaw}},
                           "feature vector: gray = [I-mean, gx, gy], color = centred channels + gx, gy, raw = channels")
      .Int("k", &LspCostOptions::kernel, "window side (k*k-1 neighbours per dilation)").Range(3, 7).Odd()
      .String("dilations", &LspCostOptions::dilations, "dilations separated by ':' or '/', each 1..32")
      .Choice<LspMetric>("metric", &LspCostOptions::metric,
                         {{"l1", LspMetric::kL1}, {"l2", LspMetric::kL2}, {"hamming", LspMetric::kHamming}},
                         "descriptor distance: l1, l2 (float32) or sign-quantised hamming (uint8)")
      .Float("tau", &LspCostOptions::tau, "hamming: bit = similarity > tau").Min(-1).Below(1)
      .Int("mean_r", &LspCostOptions::mean_r, "box radius of the local mean removed from gray/color features")
      .Range(1, 15)
      .Float("eps", &LspCostOptions::eps, "norm floor in 8-bit intensity units").Above(0);
}

std::vector<cv::Mat> FeatureMaps(const Image& image, LspFeatures features, int mean_r) {
  if (image.empty()) throw InvalidArgument("lsp: image is empty");
  std::vector<cv::Mat> channels;
  cv::split(image.pixels, channels);
  if (features == LspFeatures::kRaw) {
    for (cv::Mat& c : channels) c = c.clone();
    return channels;
  }
  const cv::Mat gray = image.Gray();
  const int w = gray.cols, h = gray.rows;
  std::vector<cv::Mat> out;
  const std::vector<cv::Mat> centred_sources =
      features == LspFeatures::kGray ? std::vector<cv::Mat>{gray} : channels;
  for (const cv::Mat& src : centred_sources) {
    const cv::Mat mean = BoxMean(src, mean_r);
    cv::Mat centred(h, w, CV_32FC1);
    for (int y = 0; y < h; ++y) {
      const float* s = src.ptr<float>(y);
      const float* m = mean.ptr<float>(y);
      float* d = centred.ptr<float>(y);
      for (int x = 0; x < w; ++x) d[x] = s[x] - m[x];
    }
    out.push_back(centred);
  }
  cv::Mat gx(h, w, CV_32FC1), gy(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    const float* row = gray.ptr<float>(y);
    const float* up = gray.ptr<float>(Clamp(y - 1, h - 1));
    const float* down = gray.ptr<float>(Clamp(y + 1, h - 1));
    float* ox = gx.ptr<float>(y);
    float* oy = gy.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      ox[x] = (row[Clamp(x + 1, w - 1)] - row[Clamp(x - 1, w - 1)]) * 0.5f;
      oy[x] = (down[x] - up[x]) * 0.5f;
    }
  }
  out.push_back(gx);
  out.push_back(gy);
  return out;
}

void ComputeLspDescriptors(const Context& context, const std::vector<cv::Mat>& features,
                           const LspCostOptions& options, LspDescriptors* out) {
  ThrowIfInvalid(options, "lsp");
  if (features.empty()) throw InvalidArgument("lsp: feature map has no channels");
  const int w = features[0].cols, h = features[0].rows;
  for (size_t c = 0; c < features.size(); ++c) {
    if (features[c].type() != CV_32FC1 || features[c].cols != w || features[c].rows != h || w == 0 || h == 0) {
      throw InvalidArgument("lsp: feature channel " + std::to_string(c) +
                            " is not a non-empty CV_32FC1 plane of the size of channel 0 (" +
                            std::to_string(w) + "x" + std::to_string(h) + ")");
    }
  }
  const std::vector<int> dilations = options.DilationList();
  const int k = options.kernel;
  const int per_dilation = k * k - 1;
  const int m_total = per_dilation * static_cast<int>(dilations.size());
  const size_t pixels = static_cast<size_t>(w) * h;
  CheckMemoryBudget(context, pixels * sizeof(float) * m_total,
                    "lsp descriptors " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(m_total) + " float32");
  out->width = w;
  out->height = h;
  out->planes.resize(m_total);
  for (cv::Mat& p : out->planes) p.create(h, w, CV_32FC1);
  const cv::Mat norm = internal::FeatureNorms(features);
  const float eps2 = options.eps * options.eps;
  ParallelFor(0, h, internal::kRowGrain, [&](int y0, int y1) {
    std::vector<float> row(static_cast<size_t>(m_total) * w);
    for (int y = y0; y < y1; ++y) {
      internal::DescriptorRow(features, norm, dilations, k, eps2, y, row.data());
      for (int m = 0; m < m_total; ++m) {
        std::copy(row.data() + static_cast<size_t>(m) * w, row.data() + static_cast<size_t>(m + 1) * w,
                  out->planes[m].ptr<float>(y));
      }
    }
  });
}

namespace internal {

cv::Mat FeatureNorms(const std::vector<cv::Mat>& features) {
  const int w = features[0].cols, h = features[0].rows, num_f = static_cast<int>(features.size());
  cv::Mat norm(h, w, CV_32FC1);
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* n = norm.ptr<float>(y);
      std::fill(n, n + w, 0.0f);
      for (int c = 0; c < num_f; ++c) {
        const float* f = features[c].ptr<float>(y);
        for (int x = 0; x < w; ++x) n[x] += f[x] * f[x];
      }
      for (int x = 0; x < w; ++x) n[x] = std::sqrt(n[x]);
    }
  });
  return norm;
}

void DescriptorRow(const std::vector<cv::Mat>& features, const cv::Mat& norm,
                   const std::vector<int>& dilations, int k, float eps2, int y, float* out) {
  const int w = features[0].cols, h = features[0].rows, num_f = static_cast<int>(features.size());
  const int half = k / 2;
  std::vector<float> dot(w);
  const float* np = norm.ptr<float>(y);
  int m = 0;
  for (int r : dilations) {
    for (int i = 0; i < k; ++i) {
      for (int j = 0; j < k; ++j) {
        if (i == half && j == half) continue;
        const int qy = Clamp(y + r * (i - half), h - 1);
        const int dx = r * (j - half);
        // Columns whose neighbour x + dx is inside the image: plain shifted loads that
        // vectorise; the few border columns use the clamped index.
        const int x0 = std::min(w, std::max(0, -dx)), x1 = std::max(x0, std::min(w, w - dx));
        std::fill(dot.begin(), dot.end(), 0.0f);
        for (int c = 0; c < num_f; ++c) {
          const float* __restrict fp = features[c].ptr<float>(y);
          const float* __restrict fq = features[c].ptr<float>(qy);
          float* __restrict acc = dot.data();
          for (int x = 0; x < x0; ++x) acc[x] += fp[x] * fq[Clamp(x + dx, w - 1)];
          for (int x = x0; x < x1; ++x) acc[x] += fp[x] * fq[x + dx];
          for (int x = x1; x < w; ++x) acc[x] += fp[x] * fq[Clamp(x + dx, w - 1)];
        }
        const float* __restrict nq = norm.ptr<float>(qy);
        float* __restrict dst = out + static_cast<size_t>(m) * w;
        const float* __restrict acc = dot.data();
        for (int x = 0; x < x0; ++x) dst[x] = acc[x] / std::max(np[x] * nq[Clamp(x + dx, w - 1)], eps2);
        for (int x = x0; x < x1; ++x) dst[x] = acc[x] / std::max(np[x] * nq[x + dx], eps2);
        for (int x = x1; x < w; ++x) dst[x] = acc[x] / std::max(np[x] * nq[Clamp(x + dx, w - 1)], eps2);
        ++m;
      }
    }
  }
}

}  // namespace internal
}  // namespace stereo::lsp
