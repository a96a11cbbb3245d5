// Which metrics each benchmark reports, computed with stereo::metrics.
#include <cmath>

#include "stereo/base/error.h"
#include "stereo/core/metrics.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

using datasets::DatasetKind;
using Columns = std::vector<std::pair<std::string, double>>;

double Bad(const metrics::RegionMetrics& region, const std::vector<float>& thresholds, float t) {
  for (size_t i = 0; i < thresholds.size(); ++i) {
    if (thresholds[i] == t && i < region.bad.size()) return region.bad[i];
  }
  return metrics::RegionMetrics::kNaN;
}

}  // namespace

Columns ScoreScene(const datasets::Scene& scene, const DisparityMap& estimate) {
  if (scene.ground_truth.empty()) {
    throw InvalidArgument("scene '" + scene.ref.name + "' has no ground truth to evaluate against");
  }
  metrics::EvaluationMasks masks;
  masks.nonoccluded = scene.nonoccluded;
  masks.object_map = scene.object_map;
  masks.nonoccluded_ground_truth = scene.ground_truth_nonoccluded;  // KITTI disp_noc values
  metrics::MetricsOptions options;
  const DatasetKind kind = scene.ref.kind;
  const bool kitti2012 = kind == DatasetKind::kKitti2012;
  const bool kitti = kitti2012 || kind == DatasetKind::kKitti2015;
  const bool eth3d = kind == DatasetKind::kEth3d;
  const bool sceneflow = kind == DatasetKind::kSceneFlow;
  options.semantics = kitti ? metrics::Semantics::kKitti
                      : sceneflow ? metrics::Semantics::kPlain
                                  : metrics::Semantics::kMiddlebury;
  options.bad_thresholds = {1.0f, 2.0f, 3.0f, 4.0f, 5.0f};
  // MiddEval3 clips estimates to [0, ndisp]; our search range bound plays ndisp's role.
  if (!kitti && !sceneflow && !eth3d) options.max_disparity = static_cast<float>(std::max(0, scene.max_disparity));
  // MiddEval3 website: errors in full-resolution pixels (H x2, Q x4); calib isint=1 rounds.
  options.error_scale = static_cast<float>(scene.ref.full_resolution_scale);
  options.round_estimates = scene.ref.round_estimates;
  const metrics::SceneMetrics m = metrics::Evaluate(estimate, scene.ground_truth, masks, options);
  const auto& t = m.bad_thresholds;
  Columns columns;
  if (kitti2012) {
    // The KITTI 2012 devkit / leaderboard: Out-Noc / Out-All (error > t px, t = 2..5, after
    // background interpolation), Avg-Noc / Avg-All, density; D1 (the 2015 rule) for comparison.
    for (float tau : {2.0f, 3.0f, 4.0f, 5.0f}) {
      const std::string name = "Out" + std::to_string(static_cast<int>(tau));
      if (m.has_occlusion_mask) columns.emplace_back(name + "_noc", Bad(m.nonoccluded, t, tau));
      columns.emplace_back(name + "_all", Bad(m.all, t, tau));
    }
    if (m.has_occlusion_mask) columns.emplace_back("Avg_noc", m.nonoccluded.epe);
    columns.emplace_back("Avg_all", m.all.epe);
    columns.emplace_back("density", m.all.density);
    columns.emplace_back("D1_all", m.all.d1);
  } else if (kitti) {
    // KITTI 2015: D1 over all / non-occluded pixels, and over background / foreground objects
    // (obj_map) when the scene has one.
    columns.emplace_back("D1_all", m.all.d1);
    if (m.has_occlusion_mask) columns.emplace_back("D1_noc", m.nonoccluded.d1);
    if (m.has_object_map) {
      columns.emplace_back("D1_bg", m.background.d1);
      columns.emplace_back("D1_fg", m.foreground.d1);
    }
    columns.emplace_back("EPE", m.all.epe);
    columns.emplace_back("density", m.all.density);
  } else if (eth3d) {
    if (m.has_occlusion_mask) columns.emplace_back("bad1.0_noc", Bad(m.nonoccluded, t, 1.0f));
    columns.emplace_back("bad1.0_all", Bad(m.all, t, 1.0f));
    columns.emplace_back("EPE", m.all.epe);
  } else if (sceneflow) {
    columns.emplace_back("EPE", m.all.epe);
    columns.emplace_back("bad1", Bad(m.all, t, 1.0f));
    columns.emplace_back("bad3", Bad(m.all, t, 3.0f));
    columns.emplace_back("invalid", m.all.invalid);
  } else {
    if (m.has_occlusion_mask) columns.emplace_back("bad2.0_noc", Bad(m.nonoccluded, t, 2.0f));
    columns.emplace_back("bad2.0_all", Bad(m.all, t, 2.0f));
    columns.emplace_back("avgerr", m.all.epe);
    columns.emplace_back("rms", m.all.rms);
    columns.emplace_back("invalid", m.all.invalid);
  }
  return columns;
}

}  // namespace stereo::eval
