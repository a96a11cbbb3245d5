// The command that produced the embedded learned_cost weights (configs/learned_cost.yaml, README
// "Hybrid pipelines"), rerun for its first iterations: the same seed must give the losses that
// the original run logged, to a relative 2e-3 (float sums may round differently across CPUs),
// and they must fall as they did. Skipped without ../shared/data (the config reads its train
// scenes).
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "train_rerun.h"

namespace {

TEST(LearnedCostTraining, ShortRerunOfTheShippedCommandMovesTheLossTheSameWay) {
  if (!std::filesystem::exists(STEREO_SHARED_DATA_DIR)) GTEST_SKIP() << "no " << STEREO_SHARED_DATA_DIR;
  // Logged by the run that produced nets/stages/weights/learned_cost.safetensors.
  const std::vector<double> reference{0.127798, 0.0766101, 0.0470174, 0.049933, 0.0425723};
  std::string log;
  const std::vector<double> losses =
      stereo::testing::RerunTraining("configs/learned_cost.yaml", static_cast<int>(reference.size()), &log);
  ASSERT_EQ(losses.size(), reference.size()) << "see " << log;
  for (size_t i = 0; i < reference.size(); ++i) {
    EXPECT_NEAR(losses[i], reference[i], 2e-3 * reference[i]) << "iteration " << i + 1;
  }
  EXPECT_LT(losses.back(), 0.9 * losses.front()) << "the loss must fall over the first iterations";
}

}  // namespace
