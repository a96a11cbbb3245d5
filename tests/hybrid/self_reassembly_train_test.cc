// The commands that produced the embedded dsr / csr weights (configs/sgm_dsr.yaml,
// configs/sgm_csr.yaml; README "Learned refinement after classical stages"), rerun for their
// first iterations: the same seed must give the losses the original runs logged (the dsr run
// used one thread, the test two: the losses must not depend on it), to a relative 1e-2: float sums
// round differently across builds and CPU tunings, and eight iterations of training carry that into
// the losses (measured 2026-12-25 against these logs, which a native build with FMA-contracted
// softmax wrote: that build within 2e-3, the portable build up to 4.4e-3, the native build with
// softmax uncontracted -- ops_reduce.cc, as now -- up to 6.2e-3; a changed seed or crop order moves
// them by tens of percent). Each iteration's loss is that of other crops, so single losses go
// up and down; over the runs the validation EPE fell (README). Skipped without ../shared/data
// (the configs read its train scenes).
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "train_rerun.h"

namespace {

void ExpectRerunLosses(const std::string& config, const std::vector<double>& reference) {
  std::string log;
  const std::vector<double> losses = stereo::testing::RerunTraining(config, static_cast<int>(reference.size()), &log);
  ASSERT_EQ(losses.size(), reference.size()) << config << ": see " << log;
  for (size_t i = 0; i < reference.size(); ++i) {
    EXPECT_NEAR(losses[i], reference[i], 1e-2 * reference[i]) << config << " iteration " << i + 1;
  }
}

TEST(SelfReassemblyTraining, ShortRerunsOfTheShippedCommandsGiveTheLoggedLosses) {
  if (!std::filesystem::exists(STEREO_SHARED_DATA_DIR)) GTEST_SKIP() << "no " << STEREO_SHARED_DATA_DIR;
  // Logged by the runs that produced nets/stages/weights/dsr.safetensors and csr.safetensors.
  ExpectRerunLosses("configs/sgm_dsr.yaml", {1.03015, 1.76782, 0.546898, 0.78582, 1.94979, 0.907262, 0.816644, 1.18983});
  ExpectRerunLosses("configs/sgm_csr.yaml", {1.17709, 2.17619, 0.945806, 1.0532, 1.9076, 1.18414, 0.997643, 1.05988});
}

}  // namespace
