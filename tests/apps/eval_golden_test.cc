// `stereo eval --json` on the KITTI 2012 / KITTI 2015 / Middlebury 2014 scenes of ../shared/data
// against tests/data/metrics/eval_golden.json: the figures that tools/audit_metrics.py found to
// agree with the official evaluation code (KITTI devkits, MiddEval3 evaldisp; see
// tests/data/metrics/audit_table.md). A metrics regression shows up here without the devkits.
// Skipped when ../shared/data is absent.
//
// If a change to the pipeline's stages (not the metrics) moves these figures on purpose, rerun
// the audit and commit both files again:
//   tools/audit_metrics.py --middeval3 ... --kitti2012 ... --kitti2015 ...
//       --golden tests/data/metrics/eval_golden.json --table tests/data/metrics/audit_table.md
// (one command line).
#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "cli_test_util.h"

namespace stereo::cli_test {
namespace {

using Figures = std::map<std::string, std::map<std::string, double>>;  // scene -> metric -> value

double Number(const cv::FileNode& node) {
  if (node.isString()) {
    const std::string text = node.string();
    if (text == "inf") return INFINITY;
    if (text == "-inf") return -INFINITY;
    return NAN;  // "nan"
  }
  return node.real();
}

// Scenes of a "results" / "scenes" array: [{"scene": ..., "metrics": {name: value}}].
Figures ReadFigures(const cv::FileNode& scenes, const std::string& pipeline) {
  Figures figures;
  for (const cv::FileNode& s : scenes) {
    if (!pipeline.empty() && s["pipeline"].string() != pipeline) continue;
    for (const cv::FileNode& m : s["metrics"]) figures[s["scene"].string()][m.name()] = Number(m);
  }
  return figures;
}

TEST(EvalGolden, SharedDataFiguresMatchTheAuditedGoldenFile) {
  const std::string shared = STEREO_SHARED_DATA_DIR;
  for (const char* d : {"kitti2012", "kitti2015", "middlebury2014"}) {
    if (!std::filesystem::is_directory(shared + "/" + d)) GTEST_SKIP() << shared << "/" << d << " is absent";
  }
  cv::FileStorage golden(STEREO_EVAL_GOLDEN, cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  ASSERT_TRUE(golden.isOpened()) << STEREO_EVAL_GOLDEN;
  ASSERT_EQ(golden["format"].string(), "stereo-eval-golden");
  const std::string pipeline = golden["pipeline"].string();
  const double tolerance = golden["tolerance"].real();
  ASSERT_GT(tolerance, 0.0);
  const Figures expected = ReadFigures(golden["scenes"], "");
  ASSERT_GE(expected.size(), 10u);

  TempDir dir;
  const std::string data = shared + "/kitti2012," + shared + "/kitti2015," + shared + "/middlebury2014";
  const RunResult r = RunStereo("eval --data '" + data + "' -p '" + pipeline + "' --threads 2 --json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  cv::FileStorage doc(r.out, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_JSON);
  ASSERT_TRUE(doc.isOpened()) << r.out;
  const Figures actual = ReadFigures(doc["results"], pipeline);

  size_t compared = 0;
  for (const auto& [scene, metrics] : expected) {
    SCOPED_TRACE(scene);
    const auto found = actual.find(scene);
    ASSERT_NE(found, actual.end()) << "scene missing from stereo eval's results";
    std::vector<std::string> got_names, want_names;
    for (const auto& m : found->second) got_names.push_back(m.first);
    for (const auto& m : metrics) want_names.push_back(m.first);
    EXPECT_EQ(got_names, want_names) << "the columns changed";
    for (const auto& [name, want] : metrics) {
      const auto got = found->second.find(name);
      if (got == found->second.end()) continue;
      if (std::isnan(want)) {
        EXPECT_TRUE(std::isnan(got->second)) << name;
      } else {
        EXPECT_NEAR(got->second, want, tolerance) << name;
      }
      ++compared;
    }
  }
  EXPECT_GE(compared, 90u);
}

}  // namespace
}  // namespace stereo::cli_test
