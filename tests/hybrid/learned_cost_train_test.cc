// The command that produced the embedded learned_cost weights (configs/learned_cost.yaml, README
// "Hybrid pipelines"), rerun for its first iterations: the same seed must give the losses that
// the original run logged, to a relative 2e-3 (float sums may round differently across CPUs),
// and they must fall as they did. Skipped without ../shared/data (the config reads its train
// scenes).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace {

// Loss column of log.csv rows 1..n (iteration, epoch, lr, loss, ...).
std::vector<double> Losses(const std::string& csv, int n) {
  std::ifstream in(csv);
  std::string line;
  std::vector<double> out;
  std::getline(in, line);  // header
  while (std::getline(in, line) && static_cast<int>(out.size()) < n) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    std::string cell;
    while (std::getline(row, cell, ',')) cells.push_back(cell);
    if (cells.size() < 4 || cells[3].empty()) continue;  // the iteration-0 validation row
    out.push_back(std::atof(cells[3].c_str()));
  }
  return out;
}

TEST(LearnedCostTraining, ShortRerunOfTheShippedCommandMovesTheLossTheSameWay) {
  if (!std::filesystem::exists(STEREO_SHARED_DATA_DIR)) GTEST_SKIP() << "no " << STEREO_SHARED_DATA_DIR;
  // Logged by the run that produced nets/stages/weights/learned_cost.safetensors.
  const std::vector<double> reference{0.127798, 0.0766101, 0.0470174, 0.049933, 0.0425723};
  const std::string out = (std::filesystem::temp_directory_path() / "stereo_learned_cost_rerun").string();
  std::filesystem::remove_all(out);
  const std::string command = std::string("cd '") + STEREO_SOURCE_DIR + "' && '" + STEREO_CLI_PATH +
                              "' train --config configs/learned_cost.yaml --out '" + out + "' --stop-after " +
                              std::to_string(reference.size()) + " --quiet --threads 2 > '" + out + ".log' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const std::vector<double> losses = Losses(out + "/log.csv", static_cast<int>(reference.size()));
  ASSERT_EQ(losses.size(), reference.size());
  for (size_t i = 0; i < reference.size(); ++i) {
    EXPECT_NEAR(losses[i], reference[i], 2e-3 * reference[i]) << "iteration " << i + 1;
  }
  EXPECT_LT(losses.back(), 0.9 * losses.front()) << "the loss must fall over the first iterations";
  std::filesystem::remove_all(out);
}

}  // namespace
