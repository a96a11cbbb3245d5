// Shared by the tests that rerun the commands behind the embedded weights (learned_cost, dsr,
// csr): `stereo train --config CONFIG --stop-after N` from the source root, and its logged losses.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace stereo::testing {

// Loss column of log.csv rows 1..n (iteration, epoch, lr, loss, ...).
inline std::vector<double> LoggedLosses(const std::string& csv, int n) {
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

// Runs the first `iterations` of `config` (relative to the source root) with two threads into a
// fresh temporary folder and returns the logged losses (empty when the command failed; `log`
// then names its output).
inline std::vector<double> RerunTraining(const std::string& config, int iterations, std::string* log) {
  const std::string out = (std::filesystem::temp_directory_path() /
                           ("stereo_rerun_" + std::filesystem::path(config).stem().string()))
                              .string();
  std::filesystem::remove_all(out);
  *log = out + ".log";
  const std::string command = std::string("cd '") + STEREO_SOURCE_DIR + "' && '" + STEREO_CLI_PATH + "' train --config " +
                              config + " --out '" + out + "' --stop-after " + std::to_string(iterations) +
                              " --quiet --threads 2 > '" + *log + "' 2>&1";
  if (std::system(command.c_str()) != 0) return {};
  std::vector<double> losses = LoggedLosses(out + "/log.csv", iterations);
  std::filesystem::remove_all(out);
  return losses;
}

}  // namespace stereo::testing
