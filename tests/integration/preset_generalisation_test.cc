// The adcensus preset on a KITTI road scene of the train split (datasets/splits/
// preset_tuning.txt): with Mei's 34-pixel arms it left horizontal streaks on the road and lost to
// sgm by a wide margin (D1 19.9 against 11.5 on 000138); its defaults must keep it level with sgm.
// The hybrid preset (learned descriptors + Census) on a held-out ETH3D scene must beat sgm, as it
// does on the held-out mean (README "Hybrid pipelines"). Shared data; skipped when absent.
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/datasets/dataset.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

// Percent of ground-truth pixels whose estimate is missing or `bad(error, gt)`.
template <typename Bad>
double ErrorRate(const DisparityMap& estimate, const DisparityMap& gt, Bad bad) {
  int counted = 0, wrong = 0;
  for (int y = 0; y < gt.height(); ++y) {
    for (int x = 0; x < gt.width(); ++x) {
      const float g = gt.at(y, x);
      if (!DisparityMap::IsValid(g)) continue;
      ++counted;
      const float d = estimate.at(y, x);
      wrong += !DisparityMap::IsValid(d) || bad(std::fabs(d - g), g);
    }
  }
  return 100.0 * wrong / counted;
}

// KITTI's D1: off by > 3 px and > 5 %.
double D1(const DisparityMap& estimate, const DisparityMap& gt) {
  return ErrorRate(estimate, gt, [](float e, float g) { return e > 3.0f && e > 0.05f * g; });
}

// ETH3D's bad-1.0 over every ground-truth pixel: off by more than 1 px.
double Bad1(const DisparityMap& estimate, const DisparityMap& gt) {
  return ErrorRate(estimate, gt, [](float e, float) { return e > 1.0f; });
}

DisparityMap RunPreset(const std::string& preset, const datasets::Scene& scene) {
  Pipeline pipeline = BuildPipeline(ResolvePipelineSpec(preset), StageRegistry::Global());
  StereoFrame frame;
  frame.left = scene.left;
  frame.right = scene.right;
  frame.min_disparity = scene.min_disparity;
  frame.max_disparity = scene.max_disparity;
  pipeline.Run(Context{}, &frame);
  return frame.disparity;
}

double PresetD1(const std::string& preset, const datasets::Scene& scene) {
  return D1(RunPreset(preset, scene), scene.ground_truth);
}

// The scene named `name` under the shared data folder `dataset`, or nullopt when absent.
std::optional<datasets::Scene> SharedScene(const std::string& dataset, const std::string& name) {
  const std::string root = std::string(STEREO_SHARED_DATA_DIR) + "/" + dataset;
  if (!std::filesystem::exists(root)) return std::nullopt;
  for (const datasets::SceneRef& r : datasets::DiscoverScenes(root)) {
    if (r.name == name) return datasets::LoadScene(r);
  }
  return std::nullopt;
}

TEST(PresetGeneralisation, AdcensusKeepsLevelWithSgmOnAKittiRoadScene) {
  const std::string root = std::string(STEREO_SHARED_DATA_DIR) + "/kitti2012";
  if (!std::filesystem::exists(root)) GTEST_SKIP() << root << " is absent";
  RegisterBuiltinStages();
  const datasets::SceneRef* ref = nullptr;
  const std::vector<datasets::SceneRef> refs = datasets::DiscoverScenes(root);
  for (const datasets::SceneRef& r : refs) {
    if (r.name == "kitti2012/training/000138_10") ref = &r;
  }
  if (ref == nullptr) GTEST_SKIP() << "kitti2012/training/000138_10 is absent";
  const datasets::Scene scene = datasets::LoadScene(*ref);
  const double sgm = PresetD1("sgm", scene), adcensus = PresetD1("adcensus", scene);
  // Measured: sgm 11.5, adcensus 10.5 (the old defaults: 19.9).
  EXPECT_LT(adcensus, sgm + 1.0) << "sgm " << sgm;
  EXPECT_LT(adcensus, 12.0);
}

TEST(PresetGeneralisation, HybridBeatsSgmOnAHeldOutEth3dScene) {
  const std::optional<datasets::Scene> scene = SharedScene("eth3d", "eth3d/delivery_area_3s");
  if (!scene) GTEST_SKIP() << "eth3d/delivery_area_3s is absent";
  RegisterBuiltinStages();
  const double sgm = Bad1(RunPreset("sgm", *scene), scene->ground_truth);
  const double hybrid = Bad1(RunPreset("hybrid", *scene), scene->ground_truth);
  // stereo eval on this scene: bad-1.0 all 15.11 (sgm) / 11.77 (hybrid); noc 13.66 / 10.14.
  EXPECT_LT(hybrid, sgm - 2.0) << "sgm " << sgm;
}

}  // namespace
}  // namespace stereo
