#include "stereo/datasets/synthetic.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "random.h"
#include "stereo/base/error.h"

namespace stereo::datasets {
namespace {

// A surface of the scene. Its disparity is an affine function of u, the x coordinate of the
// surface point in the *left* image: d(u) = a + b * u. The texture is a function of (u, y) too,
// so both views sample one and the same pattern. The background is unbounded; objects cover
// u in [x0, x1), y in [y0, y1) (left-image coordinates).
struct Surface {
  double a = 0.0, b = 0.0;
  bool unbounded = false;
  double x0 = 0, x1 = 0;
  int y0 = 0, y1 = 0;
  uint64_t salt = 0;

  bool Covers(double u, int y) const {
    return unbounded || (u >= x0 && u < x1 && y >= y0 && y < y1);
  }
  double Disparity(double u) const { return a + b * u; }
  // The u whose right-image position u - d(u) equals xr (|b| < 1 keeps this well defined).
  double SourceOf(double xr) const { return (xr + a) / (1.0 - b); }
};

// Nearer (larger disparity) wins; equal disparities go to the later surface, so left and right
// views resolve ties the same way.
bool Beats(int t, double d_t, int s, double d_s) { return d_t > d_s || (d_t == d_s && t > s); }

constexpr double kCoarseCell = 6.0;   // blob size of the low-frequency texture, pixels
constexpr double kMinLevel = 30.0;    // 8-bit intensity range of the texture
constexpr double kLevelSpan = 195.0;

double Lattice(uint64_t salt, int64_t i, int64_t j) { return ToUnit(HashCoords(salt, i, j, 0)); }

// Texture intensity (8-bit scale) of surface `salt` at (u, y), channel c: per-pixel noise for
// Census/SAD plus blobs for SGM-style smooth regions, linear in u between lattice points so a
// slanted surface seen at a fractional u is still well defined.
double Texture(uint64_t salt, double u, int y, int c) {
  const uint64_t fine_salt = Mix64(salt ^ (0x51ed27ull * (c + 1)));
  const uint64_t coarse_salt = Mix64(fine_salt ^ 0xc0a25eull);
  const double fu = std::floor(u);
  const double t = u - fu;
  const int64_t iu = static_cast<int64_t>(fu);
  const double fine = (1.0 - t) * Lattice(fine_salt, iu, y) + t * Lattice(fine_salt, iu + 1, y);

  const double gu = u / kCoarseCell, gy = y / kCoarseCell;
  const double cu = std::floor(gu), cy = std::floor(gy);
  const double tu = gu - cu, ty = gy - cy;
  const int64_t iu0 = static_cast<int64_t>(cu), iy0 = static_cast<int64_t>(cy);
  const double top = (1.0 - tu) * Lattice(coarse_salt, iu0, iy0) + tu * Lattice(coarse_salt, iu0 + 1, iy0);
  const double bottom =
      (1.0 - tu) * Lattice(coarse_salt, iu0, iy0 + 1) + tu * Lattice(coarse_salt, iu0 + 1, iy0 + 1);
  const double coarse = (1.0 - ty) * top + ty * bottom;
  return kMinLevel + kLevelSpan * (0.65 * fine + 0.35 * coarse);
}

std::vector<Surface> BuildScene(const SyntheticOptions& o) {
  SplitMix64 rng(Mix64(o.seed ^ 0x5ce7e5eedull));
  std::vector<Surface> surfaces;
  Surface background;
  background.unbounded = true;
  if (o.integer_disparities) {
    background.a = std::round(o.background_disparity);
  } else {
    background.b = o.background_slant;
    background.a = o.background_disparity - o.background_slant * (o.width - 1) / 2.0;
  }
  background.salt = rng.Next();
  surfaces.push_back(background);

  const int min_w = std::max(4, o.width / 8), max_w = std::max(min_w, o.width / 3);
  const int min_h = std::max(4, o.height / 8), max_h = std::max(min_h, o.height / 3);
  for (int i = 0; i < o.num_objects; ++i) {
    Surface s;
    const int w = rng.UniformInt(min_w, max_w), h = rng.UniformInt(min_h, max_h);
    const int x0 = rng.UniformInt(0, o.width - w), y0 = rng.UniformInt(0, o.height - h);
    s.x0 = x0;
    s.x1 = x0 + w;
    s.y0 = y0;
    s.y1 = y0 + h;
    if (o.integer_disparities) {
      const int lo = static_cast<int>(std::round(o.background_disparity)) + 1;
      const int hi = static_cast<int>(std::floor(o.max_disparity));
      s.a = rng.UniformInt(lo, hi);
    } else {
      const double lo = o.background_disparity, hi = o.max_disparity;
      // Centre disparity in (lo, hi]: 1 - Uniform() is in (0, 1].
      const double centre = lo + (hi - lo) * (1.0 - rng.Uniform());
      const double half = w / 2.0;
      const double max_slope = std::min({0.08, (centre - lo) / half, (hi - centre) / half});
      s.b = rng.Uniform(-max_slope, max_slope);
      const double cx = x0 + (w - 1) / 2.0;
      s.a = centre - s.b * cx;
    }
    s.salt = rng.Next();
    surfaces.push_back(s);
  }
  return surfaces;
}

// Index of the surface seen at left-image coordinate u on row y, -1 if none.
int Winner(const std::vector<Surface>& surfaces, double u, int y) {
  int best = -1;
  double best_d = 0.0;
  for (int s = 0; s < static_cast<int>(surfaces.size()); ++s) {
    if (!surfaces[s].Covers(u, y)) continue;
    const double d = surfaces[s].Disparity(u);
    if (best < 0 || Beats(s, d, best, best_d)) {
      best = s;
      best_d = d;
    }
  }
  return best;
}

// Index of the surface seen at right-image coordinate xr on row y (and its u), -1 if none.
int WinnerRight(const std::vector<Surface>& surfaces, double xr, int y, double* u_out) {
  int best = -1;
  double best_d = 0.0;
  for (int s = 0; s < static_cast<int>(surfaces.size()); ++s) {
    const double u = surfaces[s].SourceOf(xr);
    if (!surfaces[s].Covers(u, y)) continue;
    const double d = surfaces[s].Disparity(u);
    if (best < 0 || Beats(s, d, best, best_d)) {
      best = s;
      best_d = d;
      *u_out = u;
    }
  }
  return best;
}

// Turns rendered 8-bit-scale intensities into the Image the toolkit sees, via a matrix of the
// requested bit depth, with optional noise (drawn in row-major order from `noise`).
Image Quantise(const std::vector<double>& values, const SyntheticOptions& o, SplitMix64* noise) {
  const int type = CV_MAKETYPE(o.bit_depth == 16 ? CV_16U : CV_8U, o.channels);
  cv::Mat mat(o.height, o.width, type);
  const double scale = o.bit_depth == 16 ? 257.0 : 1.0;
  const double top = o.bit_depth == 16 ? 65535.0 : 255.0;
  size_t i = 0;
  for (int y = 0; y < o.height; ++y) {
    for (int x = 0; x < o.width; ++x) {
      for (int c = 0; c < o.channels; ++c, ++i) {
        double v = values[i];
        if (o.noise_sigma > 0.0f) v += o.noise_sigma * noise->Normal();
        const double q = std::round(std::clamp(v * scale, 0.0, top));
        if (o.bit_depth == 16) {
          mat.ptr<uint16_t>(y)[x * o.channels + c] = static_cast<uint16_t>(q);
        } else {
          mat.ptr<uint8_t>(y)[x * o.channels + c] = static_cast<uint8_t>(q);
        }
      }
    }
  }
  return Image::FromMat(mat, "synthetic image");
}

template <typename T>
bool Fail(std::string* error, const char* field, const std::string& expected, T value) {
  std::ostringstream s;
  s << "SyntheticOptions." << field << " must be " << expected << ", got " << value;
  if (error) *error = s.str();
  return false;
}

}  // namespace

bool SyntheticOptions::IsValid(std::string* error) const {
  if (width < 16 || width > 8192) return Fail(error, "width", "in 16..8192", width);
  if (height < 16 || height > 8192) return Fail(error, "height", "in 16..8192", height);
  if (channels != 1 && channels != 3) return Fail(error, "channels", "1 or 3", channels);
  if (bit_depth != 8 && bit_depth != 16) return Fail(error, "bit_depth", "8 or 16", bit_depth);
  if (!std::isfinite(background_disparity) || background_disparity < 0.0f) {
    return Fail(error, "background_disparity", "finite and >= 0", background_disparity);
  }
  if (!std::isfinite(background_slant) || std::fabs(background_slant) > 0.5f) {
    return Fail(error, "background_slant", "finite and in [-0.5, 0.5]", background_slant);
  }
  if (num_objects < 0 || num_objects > 16) return Fail(error, "num_objects", "in 0..16", num_objects);
  if (!std::isfinite(max_disparity) || max_disparity + 2.0f > static_cast<float>(width)) {
    return Fail(error, "max_disparity", "finite and <= width - 2 = " + std::to_string(width - 2),
                max_disparity);
  }
  if (!std::isfinite(noise_sigma) || noise_sigma < 0.0f || noise_sigma > 64.0f) {
    return Fail(error, "noise_sigma", "in [0, 64]", noise_sigma);
  }
  if (integer_disparities) {
    const double bg = std::round(background_disparity);
    if (bg > max_disparity) {
      return Fail(error, "max_disparity", ">= the rounded background disparity " + std::to_string(bg),
                  max_disparity);
    }
    if (num_objects > 0 && std::floor(max_disparity) < bg + 1.0) {
      return Fail(error, "max_disparity",
                  ">= rounded background disparity + 1 = " + std::to_string(bg + 1.0) +
                      " when num_objects > 0 (objects must lie in front)",
                  max_disparity);
    }
  } else {
    // The background must stay in [0, max_disparity] across the left image.
    const double half = (width - 1) / 2.0 * std::fabs(background_slant);
    if (background_disparity - half < 0.0 || background_disparity + half > max_disparity) {
      return Fail(error, "background_slant",
                  "small enough that the background disparity stays in [0, max_disparity] across "
                  "the image (it spans " +
                      std::to_string(background_disparity - half) + ".." +
                      std::to_string(background_disparity + half) + ")",
                  background_slant);
    }
    if (num_objects > 0 && !(max_disparity > background_disparity)) {
      return Fail(error, "max_disparity", "> background_disparity when num_objects > 0",
                  max_disparity);
    }
  }
  return true;
}

SyntheticPair MakeSyntheticPair(const SyntheticOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InvalidArgument(error);
  const std::vector<Surface> surfaces = BuildScene(o);
  const int w = o.width, h = o.height, nc = o.channels;

  SyntheticPair pair;
  pair.ground_truth = DisparityMap(w, h);
  pair.ground_truth_right = DisparityMap(w, h);
  pair.nonoccluded = cv::Mat(h, w, CV_8UC1, cv::Scalar(0));
  std::vector<double> left(static_cast<size_t>(w) * h * nc), right(left.size());
  double max_gt = 0.0;

  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      // Left view: the pixel sees its own u = x.
      const int s = Winner(surfaces, x, y);
      const double d = surfaces[s].Disparity(x);
      pair.ground_truth.at(y, x) = static_cast<float>(d);
      for (int c = 0; c < nc; ++c) left[(static_cast<size_t>(y) * w + x) * nc + c] = Texture(surfaces[s].salt, x, y, c);
      // Visible in the right view when its image there is inside the frame and no other surface
      // in front of it covers that spot.
      const double xr = x - d;
      bool visible = xr >= 0.0 && xr <= w - 1;
      for (int t = 0; visible && t < static_cast<int>(surfaces.size()); ++t) {
        if (t == s) continue;
        const double u = surfaces[t].SourceOf(xr);
        if (surfaces[t].Covers(u, y) && Beats(t, surfaces[t].Disparity(u), s, d)) visible = false;
      }
      pair.nonoccluded.at<uint8_t>(y, x) = visible ? 255 : 0;
      max_gt = std::max(max_gt, d);

      // Right view, rendered on its own from the same surfaces.
      double u = 0.0;
      const int r = WinnerRight(surfaces, x, y, &u);
      const double dr = surfaces[r].Disparity(u);
      pair.ground_truth_right.at(y, x) = static_cast<float>(dr);
      for (int c = 0; c < nc; ++c) right[(static_cast<size_t>(y) * w + x) * nc + c] = Texture(surfaces[r].salt, u, y, c);
      max_gt = std::max(max_gt, dr);
    }
  }

  SplitMix64 noise(Mix64(o.seed ^ 0x401533ull));
  pair.left = Quantise(left, o, &noise);
  pair.right = Quantise(right, o, &noise);
  pair.max_disparity = static_cast<int>(std::ceil(max_gt)) + 1;
  return pair;
}

}  // namespace stereo::datasets
