// DiscoverScenes / LoadScene on fixture trees of every layout, written from synthetic pairs.
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "fixture_tree.h"
#include "stereo/base/error.h"
#include "stereo/core/pipeline.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets {
namespace {

using namespace stereo::datasets::testing;  // NOLINT

// Number of pixels where the maps differ (NaN == NaN counts as equal).
int Differences(const DisparityMap& a, const DisparityMap& b) {
  if (a.values.size() != b.values.size()) return -1;
  int diff = 0;
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      const float u = a.at(y, x), v = b.at(y, x);
      const bool same = (!DisparityMap::IsValid(u) && !DisparityMap::IsValid(v)) || u == v;
      diff += same ? 0 : 1;
    }
  }
  return diff;
}

int MaskDifferences(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return -1;
  return cv::countNonZero(a != b);
}

// The non-occluded mask a loader must produce: the synthetic one, restricted to valid GT.
cv::Mat ExpectedNoc(const SyntheticPair& p, const DisparityMap& gt) {
  cv::Mat m = p.nonoccluded.clone();
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (!DisparityMap::IsValid(gt.at(y, x))) m.at<uint8_t>(y, x) = 0;
  return m;
}

class FixtureTree : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<TempDir>();
    const fs::path& root = dir_->path();
    auto add = [](const std::string& name, SyntheticPair p) { pairs_[name] = std::move(p); };
    add("middlebury2014/trainingQ/Synth", MakePair(67, 41, 3, 4, 20, 1));
    add("eth3d/synth", MakePair(53, 37, 3, 2, 12, 2));
    add("middlebury2005/Art", MakePair(67, 33, 3, 5, 40, 3));
    add("middlebury2006/Cloth1", MakePair(600, 16, 3, 5, 60, 4));
    add("middlebury2001/venus", MakePair(61, 35, 3, 3, 19, 5));
    add("middlebury2001/tsukuba", MakePair(45, 31, 3, 3, 15, 6));
    add("middlebury2003/cones", MakePair(57, 29, 3, 4, 50, 7));
    add("kitti2012/training", MakePair(71, 23, 3, 3, 30, 8));
    add("kitti2015/training/000046_10", MakePair(73, 21, 3, 4, 30, 9));
    add("sceneflow/frames_cleanpass/TRAIN/A/0000/0006", MakePair(47, 19, 3, 2, 20, 10));
    add("sceneflow/RGB_finalpass/A-0001-0002", MakePair(49, 17, 3, 2, 20, 11));
    WriteMiddlebury2014(root, pairs_["middlebury2014/trainingQ/Synth"]);
    WriteEth3d(root, pairs_["eth3d/synth"]);
    WriteMiddlebury2005(root, pairs_["middlebury2005/Art"], "Art");
    const fs::path cloth = WriteMiddlebury2005(root, pairs_["middlebury2006/Cloth1"], "Cloth1");
    WriteText(cloth / "drange.txt", "dmin=2\ndmax=96\n");
    WriteMiddleburyV2(root, pairs_["middlebury2001/venus"]);
    WriteTsukubaOriginal(root, pairs_["middlebury2001/tsukuba"]);
    WriteIm2Im6(root, pairs_["middlebury2003/cones"]);
    WriteKitti2012(root, pairs_["kitti2012/training"]);
    WriteKitti2015(root, pairs_["kitti2015/training/000046_10"]);
    WriteSceneFlowOfficial(root, pairs_["sceneflow/frames_cleanpass/TRAIN/A/0000/0006"]);
    WriteSceneFlowFlat(root, pairs_["sceneflow/RGB_finalpass/A-0001-0002"]);
    // Noise that must be ignored: an unrelated folder, a hidden folder holding a real scene.
    WriteText(root / "notes" / "readme.txt", "not a dataset");
    WriteMiddleburyV2(root / ".hidden", pairs_["middlebury2001/venus"]);
  }
  static void TearDownTestSuite() {
    dir_.reset();
    pairs_.clear();
  }

  static const fs::path& Root() { return dir_->path(); }
  static const SyntheticPair& Pair(const std::string& name) { return pairs_.at(name); }
  static SceneRef Find(const std::string& name) {
    for (const SceneRef& ref : DiscoverScenes(Root().string())) {
      if (ref.name == name) return ref;
    }
    ADD_FAILURE() << "scene " << name << " not discovered";
    return {};
  }
  // Loads the scene and checks what every layout shares: sizes, images, range clamp.
  static Scene LoadChecked(const std::string& name) {
    const SceneRef ref = Find(name);
    Scene scene = LoadScene(ref);
    const std::string key = name.rfind("kitti2012", 0) == 0 ? "kitti2012/training" : name;
    const SyntheticPair& p = Pair(key);
    EXPECT_EQ(scene.left.width(), p.left.width()) << name;
    EXPECT_EQ(scene.left.height(), p.left.height()) << name;
    EXPECT_EQ(scene.right.width(), p.left.width()) << name;
    EXPECT_EQ(scene.max_disparity, std::min(ref.max_disparity, ref.min_disparity + p.left.width())) << name;
    EXPECT_NO_THROW(ValidateFrame(MakeFrame(scene))) << name;
    return scene;
  }

  static std::unique_ptr<TempDir> dir_;
  static std::map<std::string, SyntheticPair> pairs_;
};
std::unique_ptr<TempDir> FixtureTree::dir_;
std::map<std::string, SyntheticPair> FixtureTree::pairs_;

TEST_F(FixtureTree, FindsEveryLayoutWithStableSortedNames) {
  const std::vector<SceneRef> refs = DiscoverScenes(Root().string());
  std::vector<std::string> names;
  for (const auto& r : refs) names.push_back(r.name);
  const std::vector<std::string> expected = {
      "eth3d/synth",
      "kitti2012/training/000000_10",
      "kitti2012/training/000001_10",
      "kitti2015/training/000046_10",
      "middlebury2001/tsukuba",
      "middlebury2001/venus",
      "middlebury2003/cones",
      "middlebury2005/Art",
      "middlebury2006/Cloth1",
      "middlebury2014/trainingQ/Synth",
      "sceneflow/RGB_finalpass/A-0001-0002",
      "sceneflow/frames_cleanpass/TRAIN/A/0000/0006",
  };
  EXPECT_EQ(names, expected);
  const std::map<std::string, DatasetKind> kinds = {
      {"eth3d/synth", DatasetKind::kEth3d},
      {"kitti2012/training/000000_10", DatasetKind::kKitti2012},
      {"kitti2015/training/000046_10", DatasetKind::kKitti2015},
      {"middlebury2001/tsukuba", DatasetKind::kMiddlebury2001},
      {"middlebury2001/venus", DatasetKind::kMiddlebury2001},
      {"middlebury2003/cones", DatasetKind::kMiddlebury2003},
      {"middlebury2005/Art", DatasetKind::kMiddlebury2005},
      {"middlebury2006/Cloth1", DatasetKind::kMiddlebury2005},
      {"middlebury2014/trainingQ/Synth", DatasetKind::kMiddlebury2014},
      {"sceneflow/RGB_finalpass/A-0001-0002", DatasetKind::kSceneFlow},
  };
  for (const auto& r : refs) {
    if (kinds.count(r.name)) {
      EXPECT_EQ(r.kind, kinds.at(r.name)) << r.name;
    }
    EXPECT_EQ(r.name.substr(0, r.dataset.size() + 1), r.dataset + "/") << r.name;
  }
  // Same answer twice (deterministic order).
  const std::vector<SceneRef> again = DiscoverScenes(Root().string());
  ASSERT_EQ(again.size(), refs.size());
  for (size_t i = 0; i < refs.size(); ++i) EXPECT_EQ(again[i].left, refs[i].left);
}

TEST_F(FixtureTree, NamesDoNotDependOnTheRoot) {
  const std::vector<std::pair<fs::path, std::string>> cases = {
      {Root() / "middlebury2014" / "trainingQ" / "Synth", "middlebury2014/trainingQ/Synth"},
      {Root() / "middlebury2014", "middlebury2014/trainingQ/Synth"},
      {Root() / "eth3d" / "two_view_training" / "synth", "eth3d/synth"},
      {Root() / "kitti2015" / "training", "kitti2015/training/000046_10"},
      {Root() / "FlyingThings3D" / "frames_cleanpass", "sceneflow/frames_cleanpass/TRAIN/A/0000/0006"},
      {Root() / "middlebury2001" / "venus" / "", "middlebury2001/venus"},  // trailing slash
  };
  for (const auto& [root, name] : cases) {
    const auto refs = DiscoverScenes(root.string());
    ASSERT_EQ(refs.size(), 1u) << root;
    EXPECT_EQ(refs[0].name, name) << root;
  }
  // The ETH3D scene folder alone still finds its GT in two_view_training_gt.
  EXPECT_FALSE(DiscoverScenes((Root() / "eth3d" / "two_view_training" / "synth").string())[0].ground_truth.empty());
}

TEST_F(FixtureTree, Middlebury2014PfmGtMaskAndCalibRange) {
  const std::string name = "middlebury2014/trainingQ/Synth";
  const Scene s = LoadChecked(name);
  const SyntheticPair& p = Pair(name);
  EXPECT_EQ(s.semantics, metrics::Semantics::kMiddlebury);
  EXPECT_EQ(s.ref.max_disparity, p.max_disparity);  // calib ndisp
  EXPECT_EQ(s.left.channels(), 3);
  EXPECT_EQ(cv::norm(s.left.pixels, p.left.pixels, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(s.right.pixels, p.right.pixels, cv::NORM_INF), 0.0);
  const DisparityMap gt = WithHoles(p.ground_truth, 13);
  EXPECT_EQ(Differences(s.ground_truth, gt), 0);  // INF holes came back as NaN
  EXPECT_LT(s.ground_truth.Density(), 1.0);
  EXPECT_EQ(Differences(s.ground_truth_right, p.ground_truth_right), 0);
  EXPECT_EQ(MaskDifferences(s.nonoccluded, ExpectedNoc(p, gt)), 0);
  EXPECT_TRUE(s.discontinuities.empty());
}

TEST_F(FixtureTree, Eth3dUsesDefaultRangeNotCalibNdisp) {
  const Scene s = LoadChecked("eth3d/synth");
  const SyntheticPair& p = Pair("eth3d/synth");
  EXPECT_EQ(s.ref.kind, DatasetKind::kEth3d);
  EXPECT_EQ(s.ref.max_disparity, 64);
  EXPECT_EQ(s.max_disparity, 53);  // clamped to the image width
  EXPECT_EQ(s.left.channels(), 1);
  const DisparityMap gt = WithHoles(p.ground_truth, 3);
  EXPECT_EQ(Differences(s.ground_truth, gt), 0);
  EXPECT_EQ(MaskDifferences(s.nonoccluded, ExpectedNoc(p, gt)), 0);
  DiscoverOptions o;
  o.eth3d_max_disparity = 32;
  EXPECT_EQ(DiscoverScenes((Root() / "eth3d").string(), o)[0].max_disparity, 32);
}

TEST_F(FixtureTree, Middlebury2005ScaleFromWidthAndRangeFiles) {
  {
    const Scene s = LoadChecked("middlebury2005/Art");  // 67 px wide: "third size", scale 3
    const SyntheticPair& p = Pair("middlebury2005/Art");
    EXPECT_EQ(s.ref.gt_png_scale, 3.0f);
    EXPECT_EQ(s.ref.max_disparity, 86);  // 128 at half size, scaled to third
    EXPECT_EQ(s.max_disparity, 67);      // clamped to the width
    EXPECT_EQ(s.ref.dmin_offset, 230.0f);
    EXPECT_EQ(s.ref.dataset, "middlebury2005");
    EXPECT_EQ(Differences(s.ground_truth, p.ground_truth), 0);
    EXPECT_EQ(Differences(s.ground_truth_right, p.ground_truth_right), 0);
    EXPECT_TRUE(s.nonoccluded.empty());
  }
  {
    const Scene s = LoadChecked("middlebury2006/Cloth1");  // 600 px: half size, scale 2
    const SyntheticPair& p = Pair("middlebury2006/Cloth1");
    EXPECT_EQ(s.ref.gt_png_scale, 2.0f);
    EXPECT_EQ(s.min_disparity, 2);  // drange.txt
    EXPECT_EQ(s.max_disparity, 96);
    EXPECT_EQ(s.ref.dataset, "middlebury2006");
    EXPECT_EQ(Differences(s.ground_truth, p.ground_truth), 0);
  }
}

TEST_F(FixtureTree, MiddleburyV2InfoMasksAndEvaluationRegion) {
  const Scene s = LoadChecked("middlebury2001/venus");
  const SyntheticPair& p = Pair("middlebury2001/venus");
  EXPECT_EQ(s.ref.gt_png_scale, 8.0f);
  EXPECT_EQ(s.max_disparity, p.max_disparity);  // info.txt holds max - 1
  // all.png drops a 2-pixel border from the GT.
  DisparityMap expected;
  expected.values = cv::Mat(p.ground_truth.values.size(), CV_32FC1, cv::Scalar(DisparityMap::kInvalid));
  const cv::Rect inner(2, 2, p.left.width() - 4, p.left.height() - 4);
  p.ground_truth.values(inner).copyTo(expected.values(inner));
  EXPECT_EQ(Differences(s.ground_truth, expected), 0);
  EXPECT_EQ(MaskDifferences(s.nonoccluded, ExpectedNoc(p, expected)), 0);
  EXPECT_EQ(cv::countNonZero(s.discontinuities), 3 * p.left.width());
}

TEST_F(FixtureTree, OriginalMiddlebury2001And2003Names) {
  {
    const Scene s = LoadChecked("middlebury2001/tsukuba");
    EXPECT_EQ(s.ref.gt_png_scale, 16.0f);
    EXPECT_EQ(s.ref.max_disparity, 16);
    EXPECT_EQ(Differences(s.ground_truth, Pair("middlebury2001/tsukuba").ground_truth), 0);
  }
  {
    const Scene s = LoadChecked("middlebury2003/cones");
    const SyntheticPair& p = Pair("middlebury2003/cones");
    EXPECT_EQ(s.ref.gt_png_scale, 4.0f);
    EXPECT_EQ(s.ref.max_disparity, 60);
    EXPECT_EQ(Differences(s.ground_truth, p.ground_truth), 0);
    EXPECT_EQ(Differences(s.ground_truth_right, p.ground_truth_right), 0);
  }
}

// Issue 16: the v2 masks next to the original im2/im6/disp2 names were ignored, so only the
// all-pixels figures could be reported for such scenes.
TEST(Discover, OriginalMiddlebury2003NamesReadTheV2MasksNextToThem) {
  TempDir dir;
  const SyntheticPair p = MakePair(57, 29, 3, 4, 50, 7);
  const fs::path scene = WriteIm2Im6(dir.path(), p);
  cv::imwrite((scene / "nonocc.png").string(), p.nonoccluded);
  cv::Mat all(p.nonoccluded.size(), CV_8UC1, cv::Scalar(0));
  all(cv::Rect(2, 2, all.cols - 4, all.rows - 4)).setTo(255);
  cv::imwrite((scene / "all.png").string(), all);
  cv::Mat disc(p.nonoccluded.size(), CV_8UC1, cv::Scalar(0));
  disc.rowRange(0, 3).setTo(255);
  cv::imwrite((scene / "disc.png").string(), disc);
  const std::vector<SceneRef> refs = DiscoverScenes(dir.path().string());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(refs[0].mask_encoding, MaskEncoding::kWhiteNonOccluded);
  const Scene s = LoadScene(refs[0]);
  DisparityMap expected;
  expected.values = cv::Mat(p.ground_truth.values.size(), CV_32FC1, cv::Scalar(DisparityMap::kInvalid));
  const cv::Rect inner(2, 2, p.left.width() - 4, p.left.height() - 4);
  p.ground_truth.values(inner).copyTo(expected.values(inner));
  EXPECT_EQ(Differences(s.ground_truth, expected), 0);
  ASSERT_FALSE(s.nonoccluded.empty());
  EXPECT_EQ(MaskDifferences(s.nonoccluded, ExpectedNoc(p, expected)), 0);
  EXPECT_EQ(cv::countNonZero(s.discontinuities), 3 * p.left.width());
}

TEST_F(FixtureTree, Kitti2012PrefersColourAndDerivesOcclusionFromNoc) {
  const SyntheticPair& p = Pair("kitti2012/training");
  const DisparityMap occ = WithHoles(p.ground_truth, 2);
  const Scene gray = LoadChecked("kitti2012/training/000000_10");
  const Scene colour = LoadChecked("kitti2012/training/000001_10");
  EXPECT_EQ(gray.left.channels(), 1);
  EXPECT_EQ(colour.left.channels(), 3);
  EXPECT_NE(colour.ref.left.find("colored_0"), std::string::npos);
  EXPECT_EQ(gray.semantics, metrics::Semantics::kKitti);
  EXPECT_EQ(gray.ref.max_disparity, 192);
  EXPECT_EQ(Differences(gray.ground_truth, occ), 0);  // disp_occ, 16-bit / 256
  EXPECT_EQ(MaskDifferences(gray.nonoccluded, ExpectedNoc(p, occ)), 0);
  EXPECT_FALSE(gray.ref.calib.empty());
  DiscoverOptions o;
  o.kitti_max_disparity = 256;
  for (const auto& r : DiscoverScenes((Root() / "kitti2012").string(), o)) EXPECT_EQ(r.max_disparity, 256);
}

TEST_F(FixtureTree, Kitti2015GtMaskAndObjectMap) {
  const std::string name = "kitti2015/training/000046_10";
  const Scene s = LoadChecked(name);
  const SyntheticPair& p = Pair(name);
  const DisparityMap occ = WithHoles(p.ground_truth, 3);
  EXPECT_EQ(Differences(s.ground_truth, occ), 0);
  EXPECT_EQ(MaskDifferences(s.nonoccluded, ExpectedNoc(p, occ)), 0);
  ASSERT_FALSE(s.object_map.empty());
  EXPECT_EQ(cv::countNonZero(s.object_map), cv::countNonZero(p.ground_truth.values > 4.0f));
}

TEST_F(FixtureTree, SceneFlowBothLayouts) {
  {
    const std::string name = "sceneflow/frames_cleanpass/TRAIN/A/0000/0006";
    const Scene s = LoadChecked(name);
    const SyntheticPair& p = Pair(name);
    EXPECT_EQ(s.semantics, metrics::Semantics::kPlain);
    EXPECT_EQ(s.left.channels(), 3);  // RGBA: alpha dropped
    EXPECT_EQ(cv::norm(s.left.pixels, p.left.pixels, cv::NORM_INF), 0.0);
    EXPECT_EQ(Differences(s.ground_truth, p.ground_truth), 0);
    EXPECT_EQ(Differences(s.ground_truth_right, p.ground_truth_right), 0);
    EXPECT_TRUE(s.nonoccluded.empty());
  }
  {
    const std::string name = "sceneflow/RGB_finalpass/A-0001-0002";
    const Scene s = LoadChecked(name);
    const SyntheticPair& p = Pair(name);
    EXPECT_EQ(Differences(s.ground_truth, p.ground_truth), 0);
    EXPECT_EQ(MaskDifferences(s.nonoccluded, p.nonoccluded), 0);
    EXPECT_EQ(s.ref.max_disparity, 192);
  }
}

int CountValid(const DisparityMap& d) {
  return static_cast<int>(std::lround(d.Density() * d.width() * d.height()));
}

TEST_F(FixtureTree, ScenesPlugIntoMetricsEvaluate) {
  {
    const Scene s = LoadChecked("middlebury2014/trainingQ/Synth");
    const metrics::MetricsOptions o = MetricsOptionsOf(s);
    EXPECT_EQ(o.semantics, metrics::Semantics::kMiddlebury);
    EXPECT_EQ(o.max_disparity, static_cast<float>(s.max_disparity));
    const metrics::SceneMetrics m = metrics::Evaluate(s.ground_truth, s.ground_truth, EvaluationMasksOf(s), o);
    ASSERT_TRUE(m.has_occlusion_mask);
    EXPECT_EQ(m.all.num_pixels, static_cast<size_t>(CountValid(s.ground_truth)));
    EXPECT_EQ(m.nonoccluded.num_pixels, static_cast<size_t>(cv::countNonZero(s.nonoccluded)));
    EXPECT_GT(m.occluded.num_pixels, 0u);
    EXPECT_EQ(m.all.epe, 0.0);
    for (double bad : m.all.bad) EXPECT_EQ(bad, 0.0);
  }
  {
    const Scene s = LoadChecked("kitti2015/training/000046_10");
    const metrics::MetricsOptions o = MetricsOptionsOf(s);
    EXPECT_EQ(o.semantics, metrics::Semantics::kKitti);
    DisparityMap off;  // GT + 4 px everywhere: every KITTI pixel with GT > 3 px off
    off.values = s.ground_truth.values + 4.0f;
    const metrics::SceneMetrics m = metrics::Evaluate(off, s.ground_truth, EvaluationMasksOf(s), o);
    ASSERT_TRUE(m.has_object_map);
    EXPECT_EQ(m.foreground.num_pixels + m.background.num_pixels, m.all.num_pixels);
    EXPECT_GT(m.foreground.num_pixels, 0u);
    EXPECT_NEAR(m.all.epe, 4.0, 1e-5);
  }
}

TEST(DiscoverErrors, RootMustExistBeAFolderAndHoldAScene) {
  TempDir dir;
  EXPECT_THROW(DiscoverScenes((dir.path() / "nope").string()), InvalidArgument);
  EXPECT_THROW(DiscoverScenes(""), InvalidArgument);
  WriteText(dir.path() / "file.txt", "x");
  EXPECT_THROW(DiscoverScenes((dir.path() / "file.txt").string()), InvalidArgument);
  fs::create_directories(dir.path() / "empty");
  try {
    DiscoverScenes((dir.path() / "empty").string());
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no recognisable stereo scene"), std::string::npos) << m;
    EXPECT_NE(m.find("KITTI 2015"), std::string::npos) << m;
    EXPECT_NE(m.find("im0.png"), std::string::npos) << m;
  }
  DiscoverOptions bad;
  bad.kitti_max_disparity = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("kitti_max_disparity"), std::string::npos);
  EXPECT_THROW(DiscoverScenes(dir.path().string(), bad), InvalidArgument);
}

// Runs DiscoverScenes expecting FormatError whose message contains `needle`.
void ExpectFormatError(const fs::path& root, const std::string& needle) {
  try {
    DiscoverScenes(root.string());
    ADD_FAILURE() << "expected FormatError mentioning " << needle;
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(DiscoverErrors, MissingRightImagesAreNamed) {
  const SyntheticPair p = MakePair(33, 17, 1, 2, 8, 3);
  {
    TempDir dir;
    const fs::path scene = WriteMiddlebury2014(dir.path(), p);
    fs::remove(scene / "im1.png");
    ExpectFormatError(dir.path(), "im1.png");
  }
  {
    TempDir dir;
    const fs::path split = WriteKitti2015(dir.path(), p);
    fs::remove(split / "image_3" / "000046_10.png");
    ExpectFormatError(dir.path(), "image_3/000046_10.png");
    fs::remove_all(split / "image_3");  // the whole right folder gone: still named
    ExpectFormatError(dir.path(), "image_3/000046_10.png");
  }
  {
    TempDir dir;
    const fs::path scene = WriteMiddleburyV2(dir.path(), p);
    fs::remove(scene / "imR.png");
    ExpectFormatError(dir.path(), "imR.png");
  }
  {
    TempDir dir;
    const fs::path frames = WriteSceneFlowOfficial(dir.path(), p);
    fs::remove(frames / "right" / "0006.png");
    fs::create_directories(frames / "right");
    ExpectFormatError(dir.path(), "right/0006.png");
  }
  {
    TempDir dir;  // Middlebury 2014 without calib.txt: its range is unknown
    const fs::path scene = WriteMiddlebury2014(dir.path(), p);
    fs::remove(scene / "calib.txt");
    ExpectFormatError(dir.path(), "calib.txt");
  }
}

TEST(DiscoverErrors, BadSmallTextFilesAreNamed) {
  const SyntheticPair p = MakePair(33, 17, 1, 2, 8, 3);
  {
    TempDir dir;
    const fs::path scene = WriteMiddleburyV2(dir.path(), p);
    WriteText(scene / "info.txt", "eight\n");
    ExpectFormatError(dir.path(), "info.txt");
  }
  {
    TempDir dir;  // unknown v2 scene without info.txt: the GT scale is unknown
    const fs::path scene = WriteMiddleburyV2(dir.path(), p);
    fs::remove(scene / "info.txt");
    fs::rename(scene, scene.parent_path() / "mystery");
    ExpectFormatError(dir.path(), "info.txt");
  }
  {
    TempDir dir;
    const fs::path scene = WriteMiddlebury2005(dir.path(), p, "Art");
    WriteText(scene / "drange.txt", "dmin=0\ndmax=ten\n");
    ExpectFormatError(dir.path(), "drange.txt");
  }
}

TEST(LoadErrors, SizeMismatchAndCorruptFilesNameTheFile) {
  const SyntheticPair p = MakePair(33, 17, 1, 2, 8, 3);
  const SyntheticPair small = MakePair(31, 17, 1, 2, 8, 3);
  TempDir dir;
  const fs::path scene = WriteMiddlebury2014(dir.path(), p);
  SceneRef ref = DiscoverScenes(dir.path().string()).at(0);
  EXPECT_NO_THROW(LoadScene(ref));
  auto expect_load_error = [&](const std::string& needle) {
    try {
      LoadScene(ref);
      ADD_FAILURE() << "expected an error mentioning " << needle;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  WriteU8(scene / "im1.png", small.right.ToU8());
  expect_load_error("im1.png");
  WriteU8(scene / "im1.png", p.right.ToU8());
  WritePfmGt(scene / "disp0GT.pfm", small.ground_truth);
  expect_load_error("disp0GT.pfm");
  WritePfmGt(scene / "disp0GT.pfm", p.ground_truth);
  WriteText(scene / "mask0nocc.png", "not a png");
  expect_load_error("mask0nocc.png");
  fs::remove(scene / "mask0nocc.png");
  expect_load_error("mask0nocc.png");  // listed in the ref, gone since
  SceneRef empty;
  EXPECT_THROW(LoadScene(empty), InvalidArgument);
}

TEST(Discover, DuplicateIdsGetASuffix) {
  const SyntheticPair p = MakePair(33, 17, 1, 2, 8, 3);
  TempDir dir;
  WriteMiddleburyV2(dir.path() / "copy_a", p);
  WriteMiddleburyV2(dir.path() / "copy_b", p);
  const auto refs = DiscoverScenes(dir.path().string());
  ASSERT_EQ(refs.size(), 2u);
  EXPECT_EQ(refs[0].name, "middlebury2001/venus");
  EXPECT_EQ(refs[1].name, "middlebury2001/venus#2");
  EXPECT_NE(refs[0].left.find("copy_a"), std::string::npos);  // ties broken by path
}

TEST(Discover, KindNamesRoundTrip) {
  for (DatasetKind k : {DatasetKind::kMiddlebury2014, DatasetKind::kMiddlebury2005, DatasetKind::kMiddlebury2003,
                        DatasetKind::kMiddlebury2001, DatasetKind::kKitti2012, DatasetKind::kKitti2015,
                        DatasetKind::kEth3d, DatasetKind::kSceneFlow}) {
    DatasetKind back{};
    ASSERT_TRUE(ParseDatasetKind(DatasetKindName(k), &back)) << DatasetKindName(k);
    EXPECT_EQ(back, k);
  }
  DatasetKind k{};
  EXPECT_FALSE(ParseDatasetKind("kitti", &k));
  EXPECT_STREQ(DatasetKindName(DatasetKind::kKitti2015), "kitti2015");
  EXPECT_STREQ(metrics::SemanticsName(SemanticsOf(DatasetKind::kSceneFlow)), "plain");
  EXPECT_STREQ(metrics::SemanticsName(SemanticsOf(DatasetKind::kKitti2012)), "kitti");
  EXPECT_STREQ(metrics::SemanticsName(SemanticsOf(DatasetKind::kEth3d)), "middlebury");
}

}  // namespace
}  // namespace stereo::datasets
