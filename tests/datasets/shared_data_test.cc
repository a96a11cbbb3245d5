// The real scenes: the bundled tsukuba sample (always there) and the developer set in
// ../shared/data (skipped when absent, as on users' machines).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "stereo/core/pipeline.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets {
namespace {

namespace fs = std::filesystem;

const std::string kShared = STEREO_SHARED_DATA_DIR;

double MaxGt(const DisparityMap& d) {
  double hi = -1e30;
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x)
      if (DisparityMap::IsValid(d.at(y, x))) hi = std::max<double>(hi, d.at(y, x));
  return hi;
}

int CountValid(const DisparityMap& d) {
  return static_cast<int>(std::lround(d.Density() * d.width() * d.height()));
}

// Mean |left - right| (gray) at pixels with GT, right sampled at x - round(d) or at x.
void PhotometricErrors(const Scene& s, double* with_gt, double* at_zero) {
  const cv::Mat l = s.left.Gray(), r = s.right.Gray();
  double sum_gt = 0, sum_zero = 0;
  int n = 0;
  for (int y = 0; y < l.rows; ++y) {
    for (int x = 0; x < l.cols; ++x) {
      const float d = s.ground_truth.at(y, x);
      if (!DisparityMap::IsValid(d)) continue;
      const int xr = x - static_cast<int>(std::lround(d));
      if (xr < 0 || xr >= l.cols) continue;
      sum_gt += std::fabs(l.at<float>(y, x) - r.at<float>(y, xr));
      sum_zero += std::fabs(l.at<float>(y, x) - r.at<float>(y, x));
      ++n;
    }
  }
  *with_gt = sum_gt / n;
  *at_zero = sum_zero / n;
}

TEST(BundledSample, TsukubaIsDiscoverableAndCorrect) {
  const std::string dir = BundledSampleDir();
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  const auto refs = DiscoverScenes(dir);
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(refs[0].name, "middlebury2001/tsukuba");
  EXPECT_EQ(refs[0].kind, DatasetKind::kMiddlebury2001);
  const Scene s = LoadScene(refs[0]);
  EXPECT_EQ(s.left.width(), 384);
  EXPECT_EQ(s.left.height(), 288);
  EXPECT_EQ(s.min_disparity, 0);
  EXPECT_EQ(s.max_disparity, 16);
  EXPECT_EQ(MaxGt(s.ground_truth), 14.0);  // palette PNG, value / 16
  EXPECT_EQ(CountValid(s.ground_truth), 87696);
  EXPECT_EQ(cv::countNonZero(s.nonoccluded), 85438);
  EXPECT_EQ(cv::countNonZero(s.discontinuities), 15790);
  EXPECT_NO_THROW(ValidateFrame(MakeFrame(s)));
  double with_gt = 0, at_zero = 0;
  PhotometricErrors(s, &with_gt, &at_zero);
  EXPECT_LT(with_gt, 0.5 * at_zero);
}

class SharedData : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::is_directory(kShared)) GTEST_SKIP() << kShared << " is absent";
  }
};

TEST_F(SharedData, EverySceneIsFoundWithItsKindSizeAndRange) {
  struct Expected {
    DatasetKind kind;
    int width, height, channels, max_disparity;
  };
  const std::map<std::string, Expected> expected = {
      {"eth3d/delivery_area_1l", {DatasetKind::kEth3d, 942, 489, 3, 64}},
      {"eth3d/delivery_area_1s", {DatasetKind::kEth3d, 711, 435, 3, 64}},
      {"eth3d/delivery_area_3l", {DatasetKind::kEth3d, 942, 489, 3, 64}},
      {"eth3d/delivery_area_3s", {DatasetKind::kEth3d, 711, 435, 3, 64}},
      {"eth3d/electro_1l", {DatasetKind::kEth3d, 927, 489, 3, 64}},
      {"eth3d/electro_1s", {DatasetKind::kEth3d, 717, 435, 3, 64}},
      {"eth3d/electro_3l", {DatasetKind::kEth3d, 927, 489, 3, 64}},
      {"eth3d/facade_1s", {DatasetKind::kEth3d, 707, 425, 3, 64}},
      {"eth3d/forest_1s", {DatasetKind::kEth3d, 715, 441, 3, 64}},
      {"eth3d/terrace", {DatasetKind::kEth3d, 713, 434, 3, 64}},
      {"eth3d/terrains_1l", {DatasetKind::kEth3d, 940, 491, 3, 64}},
      {"eth3d/terrains_1s", {DatasetKind::kEth3d, 713, 438, 3, 64}},
      {"kitti2012/training/000000_10", {DatasetKind::kKitti2012, 1226, 370, 3, 192}},
      {"kitti2012/training/000027_10", {DatasetKind::kKitti2012, 1241, 376, 1, 192}},
      {"kitti2012/training/000070_10", {DatasetKind::kKitti2012, 1241, 376, 3, 192}},
      {"kitti2012/training/000138_10", {DatasetKind::kKitti2012, 1242, 375, 1, 192}},
      {"kitti2012/training/000151_10", {DatasetKind::kKitti2012, 1242, 375, 1, 192}},
      {"kitti2015/training/000000_10", {DatasetKind::kKitti2015, 1242, 375, 3, 192}},
      {"kitti2015/training/000046_10", {DatasetKind::kKitti2015, 1242, 375, 3, 192}},
      {"middlebury2001/tsukuba", {DatasetKind::kMiddlebury2001, 384, 288, 3, 16}},
      {"middlebury2003/teddy", {DatasetKind::kMiddlebury2003, 450, 375, 3, 60}},
      {"middlebury2005/Books", {DatasetKind::kMiddlebury2005, 463, 370, 3, 86}},
      {"middlebury2005/Dolls", {DatasetKind::kMiddlebury2005, 463, 370, 3, 86}},
      {"middlebury2005/Moebius", {DatasetKind::kMiddlebury2005, 463, 370, 3, 86}},
      {"middlebury2006/Cloth3", {DatasetKind::kMiddlebury2005, 626, 555, 3, 128}},
      {"middlebury2014/trainingQ/ArtL", {DatasetKind::kMiddlebury2014, 347, 277, 3, 64}},
      {"middlebury2014/trainingQ/Jadeplant", {DatasetKind::kMiddlebury2014, 659, 497, 3, 160}},
      {"middlebury2014/trainingQ/Motorcycle", {DatasetKind::kMiddlebury2014, 741, 497, 3, 70}},
      {"middlebury2014/trainingQ/Piano", {DatasetKind::kMiddlebury2014, 707, 481, 3, 65}},
      {"middlebury2014/trainingQ/Pipes", {DatasetKind::kMiddlebury2014, 735, 485, 3, 75}},
      {"middlebury2014/trainingQ/Playroom", {DatasetKind::kMiddlebury2014, 699, 476, 3, 83}},
      {"middlebury2014/trainingQ/Shelves", {DatasetKind::kMiddlebury2014, 738, 497, 3, 60}},
      {"sceneflow/RGB_cleanpass/A-0000-0006", {DatasetKind::kSceneFlow, 960, 540, 3, 192}},
      {"sceneflow/RGB_cleanpass/A-0032-0006", {DatasetKind::kSceneFlow, 960, 540, 3, 192}},
      {"sceneflow/RGB_cleanpass/B-0749-0015", {DatasetKind::kSceneFlow, 960, 540, 3, 192}},
      {"sceneflow/RGB_cleanpass/TEST-A-0000-0006", {DatasetKind::kSceneFlow, 960, 540, 3, 192}},
  };
  const auto refs = DiscoverScenes(kShared);
  ASSERT_EQ(refs.size(), expected.size());
  for (const SceneRef& ref : refs) {
    ASSERT_TRUE(expected.count(ref.name)) << "unexpected scene " << ref.name;
    const Expected& e = expected.at(ref.name);
    EXPECT_EQ(ref.kind, e.kind) << ref.name;
    const Scene s = LoadScene(ref);
    EXPECT_EQ(s.left.width(), e.width) << ref.name;
    EXPECT_EQ(s.left.height(), e.height) << ref.name;
    EXPECT_EQ(s.left.channels(), e.channels) << ref.name;
    EXPECT_EQ(s.max_disparity, e.max_disparity) << ref.name;
    // MiddEval3 trainingQ: figures in full-resolution pixels (x4); elsewhere as evaluated.
    EXPECT_EQ(ref.full_resolution_scale, e.kind == DatasetKind::kMiddlebury2014 ? 4 : 1) << ref.name;
    ASSERT_FALSE(s.ground_truth.empty()) << ref.name;
    // Every GT value lies inside the search range, and the GT really matches the pair: warping
    // the right image by it lowers the photometric error well below the zero-disparity error
    // (a wrong scale or sign would not). Most scenes get below half; ETH3D delivery_area_3s and
    // electro_3l and Middlebury 2014 ArtL (exposure differences, large untextured areas) reach
    // 0.52-0.57, so the bound is 0.6.
    EXPECT_LT(MaxGt(s.ground_truth), s.max_disparity) << ref.name;
    double with_gt = 0, at_zero = 0;
    PhotometricErrors(s, &with_gt, &at_zero);
    EXPECT_LT(with_gt, 0.6 * at_zero) << ref.name << ": " << with_gt << " vs " << at_zero;
    EXPECT_NO_THROW(ValidateFrame(MakeFrame(s))) << ref.name;
    // The scene plugs into the metrics: the GT scored against itself is perfect.
    const metrics::SceneMetrics m =
        metrics::Evaluate(s.ground_truth, s.ground_truth, EvaluationMasksOf(s), MetricsOptionsOf(s));
    EXPECT_EQ(m.all.num_pixels, static_cast<size_t>(CountValid(s.ground_truth))) << ref.name;
    EXPECT_EQ(m.all.epe, 0.0) << ref.name;
    EXPECT_EQ(m.has_occlusion_mask, !s.nonoccluded.empty()) << ref.name;
  }
}

// The preset-tuning split (datasets/splits/preset_tuning.txt) names every scene once.
TEST_F(SharedData, PresetTuningSplitCoversEveryScene) {
  std::ifstream in(std::string(STEREO_SOURCE_DIR) + "/datasets/splits/preset_tuning.txt");
  ASSERT_TRUE(in.good());
  std::map<std::string, std::string> split;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.find(' ');
    ASSERT_NE(space, std::string::npos) << line;
    const std::string part = line.substr(0, space), scene = line.substr(space + 1);
    ASSERT_TRUE(part == "train" || part == "held_out") << line;
    EXPECT_TRUE(split.emplace(scene, part).second) << scene << " listed twice";
  }
  std::map<std::string, int> count;
  for (const SceneRef& ref : DiscoverScenes(kShared)) {
    ASSERT_TRUE(split.count(ref.name)) << ref.name << " is in neither split";
    ++count[split[ref.name]];
  }
  EXPECT_EQ(count["train"] + count["held_out"], static_cast<int>(split.size())) << "split names a missing scene";
  EXPECT_EQ(count["train"], 11);
}

SceneRef Find(const std::string& name) {
  for (const auto& ref : DiscoverScenes(kShared)) {
    if (ref.name == name) return ref;
  }
  ADD_FAILURE() << name << " not found";
  return {};
}

TEST_F(SharedData, KnownGroundTruthFacts) {
  {
    const Scene s = LoadScene(Find("middlebury2001/tsukuba"));
    EXPECT_EQ(MaxGt(s.ground_truth), 14.0);
    EXPECT_EQ(cv::countNonZero(s.nonoccluded), 85438);
  }
  {
    const Scene s = LoadScene(Find("middlebury2014/trainingQ/Motorcycle"));
    EXPECT_EQ(s.ref.max_disparity, 70);  // calib ndisp
    EXPECT_NEAR(MaxGt(s.ground_truth), 62.877, 0.01);
    EXPECT_EQ(cv::countNonZero(s.nonoccluded), 319078);  // mask0nocc == 255
    EXPECT_FALSE(s.ground_truth_right.empty());
  }
  {
    const Scene s = LoadScene(Find("kitti2015/training/000046_10"));
    EXPECT_EQ(CountValid(s.ground_truth), 55068);
    EXPECT_NEAR(s.ground_truth.Density(), 0.1182, 0.0001);
    EXPECT_NEAR(MaxGt(s.ground_truth), 65.7, 0.1);
    EXPECT_TRUE(s.nonoccluded.empty());  // no disp_noc_0 shipped
    EXPECT_EQ(s.semantics, metrics::Semantics::kKitti);
  }
  {
    const Scene s = LoadScene(Find("kitti2012/training/000070_10"));
    EXPECT_NE(s.ref.left.find("colored_0"), std::string::npos);
    EXPECT_NEAR(s.ground_truth.Density(), 0.294, 0.001);  // disp_occ
    EXPECT_NEAR(MaxGt(s.ground_truth), 147.0, 0.1);
    EXPECT_NEAR(cv::countNonZero(s.nonoccluded) / (1241.0 * 376.0), 0.288, 0.001);  // disp_noc
  }
  {
    const Scene s = LoadScene(Find("eth3d/terrace"));
    EXPECT_NEAR(s.ground_truth.Density(), 0.532, 0.001);
    EXPECT_NEAR(MaxGt(s.ground_truth), 17.4, 0.05);
    EXPECT_TRUE(s.nonoccluded.empty());
  }
  {
    const Scene s = LoadScene(Find("middlebury2006/Cloth3"));
    EXPECT_EQ(s.ref.gt_png_scale, 2.0f);  // half size
    EXPECT_EQ(MaxGt(s.ground_truth), 83.0);
    EXPECT_FALSE(s.ground_truth_right.empty());
  }
  {
    const Scene s = LoadScene(Find("middlebury2003/teddy"));
    EXPECT_EQ(s.ref.gt_png_scale, 4.0f);
    EXPECT_EQ(MaxGt(s.ground_truth), 52.75);
  }
  {
    const Scene s = LoadScene(Find("sceneflow/RGB_cleanpass/A-0032-0006"));
    EXPECT_EQ(s.ground_truth.Density(), 1.0);
    EXPECT_NEAR(MaxGt(s.ground_truth), 130.4, 0.1);
    EXPECT_EQ(cv::countNonZero(s.nonoccluded), 960 * 540 - 77933);
    EXPECT_EQ(s.semantics, metrics::Semantics::kPlain);
  }
}

TEST_F(SharedData, BundledSampleIsTheSharedTsukuba) {
  const Scene a = LoadScene(DiscoverScenes(BundledSampleDir()).at(0));
  const Scene b = LoadScene(Find("middlebury2001/tsukuba"));
  EXPECT_EQ(cv::norm(a.left.pixels, b.left.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.right.pixels, b.right.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(a.nonoccluded != b.nonoccluded), 0);
}

}  // namespace
}  // namespace stereo::datasets
