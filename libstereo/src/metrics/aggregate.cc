// Aggregation of per-scene figures, and the names/values used for tables.
#include <cmath>
#include <cstdio>
#include <functional>

#include "stereo/base/error.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

constexpr Region kRegions[] = {Region::kAll,        Region::kNonoccluded, Region::kOccluded,
                               Region::kForeground, Region::kBackground,  Region::kSparseAll,
                               Region::kSparseNonoccluded};

RegionMetrics& MutableRegion(SceneMetrics* scene, Region region) {
  return const_cast<RegionMetrics&>(GetRegion(*scene, region));
}

// Accumulates sum(w * v) / sum(w) over the entries with w > 0 and v not NaN.
class WeightedMean {
 public:
  void Add(double value, double weight) {
    if (!(weight > 0.0) || std::isnan(value)) return;
    // INF * weight stays INF (a90 of Middlebury regions with many invalid pixels).
    sum_ += value * weight;
    weight_ += weight;
  }
  double Get() const { return weight_ > 0.0 ? sum_ / weight_ : RegionMetrics::kNaN; }

 private:
  double sum_ = 0.0, weight_ = 0.0;
};

SceneMetrics Aggregate(const std::vector<SceneMetrics>& scenes, bool pixel_weighted, const char* what) {
  if (scenes.empty()) throw InvalidArgument(std::string(what) + ": no scenes to aggregate");
  SceneMetrics out;
  out.bad_thresholds = scenes.front().bad_thresholds;
  out.num_scenes = 0;
  for (const SceneMetrics& s : scenes) {
    if (s.bad_thresholds != out.bad_thresholds) {
      throw InvalidArgument(std::string(what) + ": scenes were evaluated with different bad thresholds (" +
                            std::to_string(s.bad_thresholds.size()) + " vs " +
                            std::to_string(out.bad_thresholds.size()) + " values)");
    }
    out.has_occlusion_mask = out.has_occlusion_mask || s.has_occlusion_mask;
    out.has_object_map = out.has_object_map || s.has_object_map;
    out.num_scenes += s.num_scenes;
  }
  const size_t num_bad = out.bad_thresholds.size();
  for (Region region : kRegions) {
    WeightedMean epe, rms_sq, a90, d1, invalid, density;
    std::vector<WeightedMean> bad(num_bad);
    RegionMetrics& r = MutableRegion(&out, region);
    for (const SceneMetrics& s : scenes) {
      const RegionMetrics& m = GetRegion(s, region);
      r.num_pixels += m.num_pixels;
      r.num_estimated += m.num_estimated;
      r.num_error_pixels += m.num_error_pixels;
      r.num_rate_pixels += m.num_rate_pixels;
      if (m.num_pixels == 0) continue;  // region absent from this scene
      // Mean over scenes: every scene with the region weighs 1.
      const double w_error = pixel_weighted ? static_cast<double>(m.num_error_pixels) : 1.0;
      const double w_rate = pixel_weighted ? static_cast<double>(m.num_rate_pixels) : 1.0;
      const double w_pixels = pixel_weighted ? static_cast<double>(m.num_pixels) : 1.0;
      epe.Add(m.epe, w_error);
      rms_sq.Add(pixel_weighted ? m.rms * m.rms : m.rms, w_error);
      a90.Add(m.a90, w_pixels);
      d1.Add(m.d1, w_rate);
      for (size_t k = 0; k < num_bad && k < m.bad.size(); ++k) bad[k].Add(m.bad[k], w_rate);
      invalid.Add(m.invalid, w_pixels);
      density.Add(m.density, w_pixels);
    }
    r.epe = epe.Get();
    r.rms = pixel_weighted ? std::sqrt(rms_sq.Get()) : rms_sq.Get();
    r.a90 = a90.Get();
    r.d1 = d1.Get();
    r.bad.resize(num_bad);
    for (size_t k = 0; k < num_bad; ++k) r.bad[k] = bad[k].Get();
    r.invalid = invalid.Get();
    r.density = density.Get();
  }
  return out;
}

}  // namespace

SceneMetrics MeanOverScenes(const std::vector<SceneMetrics>& scenes) {
  return Aggregate(scenes, /*pixel_weighted=*/false, "MeanOverScenes");
}

SceneMetrics PixelWeightedOverScenes(const std::vector<SceneMetrics>& scenes) {
  return Aggregate(scenes, /*pixel_weighted=*/true, "PixelWeightedOverScenes");
}

const char* RegionName(Region region) {
  switch (region) {
    case Region::kAll: return "all";
    case Region::kNonoccluded: return "noc";
    case Region::kOccluded: return "occ";
    case Region::kForeground: return "fg";
    case Region::kBackground: return "bg";
    case Region::kSparseAll: return "sparse_all";
    case Region::kSparseNonoccluded: return "sparse_noc";
  }
  return "?";
}

const RegionMetrics& GetRegion(const SceneMetrics& scene, Region region) {
  switch (region) {
    case Region::kAll: return scene.all;
    case Region::kNonoccluded: return scene.nonoccluded;
    case Region::kOccluded: return scene.occluded;
    case Region::kForeground: return scene.foreground;
    case Region::kBackground: return scene.background;
    case Region::kSparseAll: return scene.sparse_all;
    case Region::kSparseNonoccluded: return scene.sparse_nonoccluded;
  }
  throw InvalidArgument("GetRegion: unknown region " + std::to_string(static_cast<int>(region)));
}

std::vector<Region> AvailableRegions(const SceneMetrics& scene) {
  std::vector<Region> regions;
  for (Region region : kRegions) {
    const bool needs_occ = region == Region::kNonoccluded || region == Region::kOccluded ||
                           region == Region::kSparseNonoccluded;
    const bool needs_obj = region == Region::kForeground || region == Region::kBackground;
    if ((needs_occ && !scene.has_occlusion_mask) || (needs_obj && !scene.has_object_map)) continue;
    regions.push_back(region);
  }
  return regions;
}

std::vector<std::string> MetricNames(const std::vector<float>& bad_thresholds) {
  std::vector<std::string> names = {"epe", "rms", "a90"};
  for (float t : bad_thresholds) {
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "bad%g", static_cast<double>(t));
    names.push_back(buffer);
  }
  names.insert(names.end(), {"d1", "invalid", "density"});
  return names;
}

std::vector<double> MetricValues(const RegionMetrics& region) {
  std::vector<double> values = {region.epe, region.rms, region.a90};
  values.insert(values.end(), region.bad.begin(), region.bad.end());
  values.insert(values.end(), {region.d1, region.invalid, region.density});
  return values;
}

const char* SemanticsName(Semantics semantics) {
  switch (semantics) {
    case Semantics::kMiddlebury: return "middlebury";
    case Semantics::kKitti: return "kitti";
    case Semantics::kPlain: return "plain";
  }
  return "?";
}

Semantics ParseSemantics(const std::string& name) {
  for (Semantics s : {Semantics::kMiddlebury, Semantics::kKitti, Semantics::kPlain}) {
    if (name == SemanticsName(s)) return s;
  }
  throw InvalidArgument("unknown evaluation semantics '" + name + "', expected one of {middlebury, kitti, plain}");
}

}  // namespace stereo::metrics
