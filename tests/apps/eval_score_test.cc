// ScoreScene's columns under each benchmark's own names and conventions, on tiny in-memory
// scenes whose figures are derived by hand in the comments; and the tables' convention notes.
#include <cmath>
#include <limits>
#include <map>

#include <gtest/gtest.h>

#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

using datasets::DatasetKind;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kTol = 1e-4;

DisparityMap MapOf(std::initializer_list<std::initializer_list<float>> rows) {
  DisparityMap map(static_cast<int>(rows.begin()->size()), static_cast<int>(rows.size()));
  int y = 0;
  for (const auto& row : rows) {
    int x = 0;
    for (float v : row) map.at(y, x++) = v;
    ++y;
  }
  return map;
}

cv::Mat MaskOf(std::initializer_list<std::initializer_list<int>> rows) {
  cv::Mat mask(static_cast<int>(rows.size()), static_cast<int>(rows.begin()->size()), CV_8UC1);
  int y = 0;
  for (const auto& row : rows) {
    int x = 0;
    for (int v : row) mask.at<uchar>(y, x++) = static_cast<uchar>(v);
    ++y;
  }
  return mask;
}

std::map<std::string, double> ByName(const std::vector<std::pair<std::string, double>>& columns) {
  return std::map<std::string, double>(columns.begin(), columns.end());
}

std::vector<std::string> Names(const std::vector<std::pair<std::string, double>>& columns) {
  std::vector<std::string> names;
  for (const auto& c : columns) names.push_back(c.first);
  return names;
}

// A KITTI frame (4x2):
//   GT (disp_occ)  10 10 10 10      estimate  10 14 10  10      obj_map  0 1 1 0
//                  20 20 20 20                20 20 25 NaN              0 0 0 1
//   disp_noc       10 11 10 10      (noc = the 6 pixels valid in disp_noc)
//                  20 20 NaN NaN
// Interpolation fills (1,3) from its left neighbour: 25. Errors vs disp_occ: 0 4 0 0 / 0 0 5 5
// (sum 14, mean 1.75); D1 outliers (> 3 px and > 5%): (0,1) 40%, (1,2) 25%, (1,3) 25%.
// Against disp_noc's own values (0,1) has error 3: not > 3, so nothing is a noc outlier.
datasets::Scene KittiScene(DatasetKind kind) {
  datasets::Scene scene;
  scene.ref.kind = kind;
  scene.ref.name = std::string(datasets::DatasetKindName(kind)) + "/training/000000_10";
  scene.ground_truth = MapOf({{10, 10, 10, 10}, {20, 20, 20, 20}});
  scene.ground_truth_nonoccluded = MapOf({{10, 11, 10, 10}, {20, 20, kNaN, kNaN}});
  scene.nonoccluded = MaskOf({{255, 255, 255, 255}, {255, 255, 0, 0}});
  scene.max_disparity = 192;
  return scene;
}
const DisparityMap kKittiEstimate = MapOf({{10, 14, 10, 10}, {20, 20, 25, kNaN}});

TEST(ScoreScene, Kitti2015D1AllNocAndObjectsFromTheDevkitRules) {
  datasets::Scene scene = KittiScene(DatasetKind::kKitti2015);
  scene.object_map = MaskOf({{0, 1, 1, 0}, {0, 0, 0, 1}});
  const auto columns = ScoreScene(scene, kKittiEstimate);
  EXPECT_EQ(Names(columns), (std::vector<std::string>{"D1_all", "D1_noc", "D1_bg", "D1_fg", "EPE", "density"}));
  const auto m = ByName(columns);
  EXPECT_NEAR(m.at("D1_all"), 100.0 * 3 / 8, kTol);
  EXPECT_NEAR(m.at("D1_noc"), 0.0, kTol);  // scored against disp_noc (vs disp_occ: 1/6)
  EXPECT_NEAR(m.at("D1_bg"), 100.0 * 1 / 5, kTol);  // bg (0,0) (0,3) (1,0) (1,1) (1,2): (1,2)
  EXPECT_NEAR(m.at("D1_fg"), 100.0 * 2 / 3, kTol);  // fg (0,1) (0,2) (1,3): (0,1), (1,3)
  EXPECT_NEAR(m.at("EPE"), 14.0 / 8, kTol);
  EXPECT_NEAR(m.at("density"), 100.0 * 7 / 8, kTol);
  // Without disp_noc's values the noc region falls back to disp_occ's: (0,1) is an outlier.
  scene.ground_truth_nonoccluded = DisparityMap();
  EXPECT_NEAR(ByName(ScoreScene(scene, kKittiEstimate)).at("D1_noc"), 100.0 / 6, kTol);
  // No obj_map, no disp_noc: only the figures over all pixels.
  scene.object_map = cv::Mat();
  scene.nonoccluded = cv::Mat();
  EXPECT_EQ(Names(ScoreScene(scene, kKittiEstimate)), (std::vector<std::string>{"D1_all", "EPE", "density"}));
}

TEST(ScoreScene, Kitti2012OutNocOutAllAvgUnderTheDevkitNames) {
  const datasets::Scene scene = KittiScene(DatasetKind::kKitti2012);
  const auto columns = ScoreScene(scene, kKittiEstimate);
  EXPECT_EQ(Names(columns), (std::vector<std::string>{"Out2_noc", "Out2_all", "Out3_noc", "Out3_all", "Out4_noc",
                                                      "Out4_all", "Out5_noc", "Out5_all", "Avg_noc", "Avg_all",
                                                      "density", "D1_all"}));
  const auto m = ByName(columns);
  // All pixels, errors 0 4 0 0 / 0 0 5 5: > 2 and > 3: three; > 4: two; > 5: none (5 is not > 5).
  EXPECT_NEAR(m.at("Out2_all"), 100.0 * 3 / 8, kTol);
  EXPECT_NEAR(m.at("Out3_all"), 100.0 * 3 / 8, kTol);
  EXPECT_NEAR(m.at("Out4_all"), 100.0 * 2 / 8, kTol);
  EXPECT_NEAR(m.at("Out5_all"), 0.0, kTol);
  // Noc vs disp_noc: errors 0 3 0 0 / 0 0: one > 2, none > 3. No 5% rule: (0,1) is an Out-2.
  EXPECT_NEAR(m.at("Out2_noc"), 100.0 / 6, kTol);
  EXPECT_NEAR(m.at("Out3_noc"), 0.0, kTol);
  EXPECT_NEAR(m.at("Avg_noc"), 3.0 / 6, kTol);
  EXPECT_NEAR(m.at("Avg_all"), 14.0 / 8, kTol);
  EXPECT_NEAR(m.at("density"), 100.0 * 7 / 8, kTol);
  EXPECT_NEAR(m.at("D1_all"), 100.0 * 3 / 8, kTol);
  // The 5% rule matters for D1 only: at GT 100 an error of 4 is an Out-3 but not a D1 outlier.
  datasets::Scene far = scene;
  far.ground_truth = MapOf({{100}});
  far.ground_truth_nonoccluded = DisparityMap();
  far.nonoccluded = cv::Mat();
  const auto f = ByName(ScoreScene(far, MapOf({{104}})));
  EXPECT_NEAR(f.at("Out3_all"), 100.0, kTol);
  EXPECT_NEAR(f.at("D1_all"), 0.0, kTol);
}

// MiddEval3 trainingQ: the website's thresholds and errors are in full-resolution pixels.
//   GT  10   10    10   20     estimate  10.4  10.6  NaN  18.7      (ndisp 64)
// Q-pixel errors 0.4 0.6 - 1.3 -> x4: 1.6 2.4 - 5.2; bad2.0 = 2.4, 5.2 and the invalid one.
// With isint=1 the estimates are rounded first: 10 11 - 19 -> errors 0 1 - 1 -> x4: 0 4 - 4.
TEST(ScoreScene, Middlebury2014QuarterSizeInFullResolutionPixelsAndIsint) {
  datasets::Scene scene;
  scene.ref.kind = DatasetKind::kMiddlebury2014;
  scene.ref.name = "middlebury2014/trainingQ/Tiny";
  scene.ref.full_resolution_scale = 4;
  scene.ground_truth = MapOf({{10, 10, 10, 20}});
  scene.max_disparity = 64;
  const DisparityMap estimate = MapOf({{10.4f, 10.6f, kNaN, 18.7f}});
  auto m = ByName(ScoreScene(scene, estimate));
  EXPECT_NEAR(m.at("bad2.0_all"), 100.0 * 3 / 4, kTol);
  EXPECT_NEAR(m.at("avgerr"), (1.6 + 2.4 + 5.2) / 3, kTol);
  EXPECT_NEAR(m.at("rms"), std::sqrt((1.6 * 1.6 + 2.4 * 2.4 + 5.2 * 5.2) / 3), kTol);
  EXPECT_NEAR(m.at("invalid"), 25.0, kTol);
  scene.ref.round_estimates = true;
  m = ByName(ScoreScene(scene, estimate));
  EXPECT_NEAR(m.at("bad2.0_all"), 100.0 * 3 / 4, kTol);
  EXPECT_NEAR(m.at("avgerr"), 8.0 / 3, kTol);
  // Scale 1 (the old behaviour): errors 0.4 0.6 1.3, none > 2; only the invalid pixel is bad.
  scene.ref.round_estimates = false;
  scene.ref.full_resolution_scale = 1;
  m = ByName(ScoreScene(scene, estimate));
  EXPECT_NEAR(m.at("bad2.0_all"), 25.0, kTol);
  EXPECT_NEAR(m.at("avgerr"), (0.4 + 0.6 + 1.3) / 3, kTol);
}

TEST(EvalTables, BenchmarkConventionsAreStatedUnderTheHeadingAndNocColumnsStayPaired) {
  EvalRun run;
  run.pipelines = {"p"};
  run.specs = {"wta"};
  SceneResult a;
  a.pipeline = "p";
  a.dataset = "kitti2012";
  a.scene = "kitti2012/training/000000_10";
  a.metrics = {{"Out2_all", 1.0}, {"Avg_all", 2.0}};  // a frame without disp_noc
  SceneResult b = a;
  b.scene = "kitti2012/training/000027_10";
  b.metrics = {{"Out2_noc", 3.0}, {"Out2_all", 4.0}, {"Avg_noc", 5.0}, {"Avg_all", 6.0}};
  SceneResult c = a;
  c.dataset = "middlebury2014";
  c.scene = "middlebury2014/trainingQ/Motorcycle";
  c.metrics = {{"bad2.0_all", 7.0}};
  run.results = {a, b, c};
  const std::string table = RenderTables(run, TableFormat::kMarkdown);
  EXPECT_NE(table.find("| pipeline | scene | Out2_noc | Out2_all | Avg_noc | Avg_all | time_s |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("| p | kitti2012/training/000000_10 | - | 1.000 | - | 2.000 |"), std::string::npos) << table;
  EXPECT_NE(table.find("### kitti2012: per scene\n\nKITTI 2012 devkit: OutN"), std::string::npos) << table;
  EXPECT_NE(table.find("### middlebury2014: per scene\n\nbad-t, avgerr and rms in full-resolution pixels"),
            std::string::npos) << table;
}

}  // namespace
}  // namespace stereo::eval
