// Registration, option parsing and whole pipelines, including a real KITTI pair.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "stereo/aggregation/aggregation.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/pipeline.h"
#include "test_volumes.h"

namespace stereo::aggregation {
namespace {

// A cost stage for the tests: 9x7 census Hamming distance on the gray images (uint8).
struct TestCensusOptions {
  bool IsValid(std::string*) const { return true; }
  static OptionsSchema<TestCensusOptions> Schema() { return {}; }
};

class TestCensusStage : public Stage {
 public:
  explicit TestCensusStage(const TestCensusOptions&) {}
  std::string_view name() const override { return "test_census"; }
  StageKind kind() const override { return StageKind::kCost; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context&, StereoFrame* f) const override {
    const cv::Mat l = f->left.Gray(), r = f->right.Gray();
    const int w = l.cols, h = l.rows;
    auto census = [&](const cv::Mat& m) {
      std::vector<uint64_t> codes(static_cast<size_t>(w) * h);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          uint64_t code = 0;
          for (int dy = -3; dy <= 3; ++dy)
            for (int dx = -4; dx <= 4; ++dx) {
              const int yy = std::clamp(y + dy, 0, h - 1), xx = std::clamp(x + dx, 0, w - 1);
              code = (code << 1) | (m.at<float>(yy, xx) < m.at<float>(y, x));
            }
          codes[static_cast<size_t>(y) * w + x] = code;
        }
      return codes;
    };
    const auto cl = census(l), cr = census(r);
    f->cost.Reset(w, h, f->min_disparity, f->num_disparities(), CostType::kU8, Polarity::kCost);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < f->num_disparities(); ++k) {
          const int xr = x - f->min_disparity - k;
          f->cost.at<uint8_t>(y, x, k) =
              xr < 0 || xr >= w ? 255
                                : static_cast<uint8_t>(__builtin_popcountll(cl[y * w + x] ^ cr[y * w + xr]));
        }
  }
};

StageRegistry MakeRegistry() {
  StageRegistry registry;
  RegisterAggregationStages(&registry);
  registry.Register<TestCensusStage, TestCensusOptions>("test_census", StageKind::kCost, "test");
  return registry;
}

TEST(AggregationStages, AreRegisteredWithKindsAndDefaults) {
  const StageRegistry registry = MakeRegistry();
  for (const char* name : {"box", "cbca", "sgm", "scanline"}) {
    ASSERT_NE(registry.Find(name), nullptr) << name;
    EXPECT_EQ(registry.Find(name)->kind, StageKind::kAggregation);
  }
  ASSERT_NE(registry.Find("wta"), nullptr);
  EXPECT_EQ(registry.Find("wta")->kind, StageKind::kOptimization);
  const StageInfo* sgm = registry.Find("sgm");
  ASSERT_EQ(sgm->options.size(), 5u);
  EXPECT_EQ(sgm->options[0].key, "paths");
  EXPECT_EQ(sgm->options[0].default_value, "8");
  auto wta = registry.Create("wta", {{"subpixel", "equiangular"}, {"right", "true"}});
  EXPECT_EQ(wta->outputs(), kFieldDisparity | kFieldDisparityRight);
}

TEST(AggregationStages, InvalidOptionsAreRejectedThroughTheRegistry) {
  const StageRegistry registry = MakeRegistry();
  auto expect_invalid = [&](const char* stage, OptionList options, const char* text) {
    try {
      registry.Create(stage, options);
      ADD_FAILURE() << stage << " accepted bad options";
    } catch (const OptionError& e) {
      EXPECT_EQ(e.reason(), OptionError::Reason::kInvalid) << e.what();
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  expect_invalid("sgm", {{"paths", "6"}}, "4, 8 or 16");
  expect_invalid("sgm", {{"p1", "20"}, {"p2", "10"}}, "p2 must be >= p1");
  expect_invalid("box", {{"r", "-1"}}, "stage 'box': r must be in 0..50, got -1");
  expect_invalid("cbca", {{"l2", "40"}}, "l2");
  expect_invalid("scanline", {{"pi2", "0.5"}}, "pi2");
  expect_invalid("wta", {{"uniqueness", "200"}}, "uniqueness");
  EXPECT_THROW(registry.Create("wta", {{"subpixel", "cubic"}}), OptionError);
}

Image Load(const std::string& path) { return io::ReadImage(path); }

TEST(AggregationStages, PipelinesOnSyntheticShiftAreExact) {
  // Right image = left shifted by 6 pixels: every pipeline finds d = 6 in the textured interior.
  const Image left = testing::BlockyImage(97, 41, 3, 3, 30.0f);
  cv::Mat shifted(41, 97, CV_32FC3, cv::Scalar::all(0));
  left.pixels.colRange(6, 97).copyTo(shifted.colRange(0, 91));
  Image right;
  right.pixels = shifted;
  const StageRegistry registry = MakeRegistry();
  for (const std::vector<std::string>& names :
       {std::vector<std::string>{"test_census", "sgm", "wta"},
        std::vector<std::string>{"test_census", "box", "wta"},
        std::vector<std::string>{"test_census", "cbca", "scanline", "wta"}}) {
    Pipeline p;
    for (const auto& n : names) p.Add(registry.Create(n, {}));
    StereoFrame f;
    f.left = left;
    f.right = right;
    f.min_disparity = -3;
    f.max_disparity = 16;
    p.Run(Context{}, &f);
    int good = 0, total = 0;
    for (int y = 5; y < 36; ++y)
      for (int x = 20; x < 80; ++x) {
        ++total;
        good += f.disparity.at(y, x) == 6.0f;
      }
    EXPECT_GT(good, total * 95 / 100) << p.Describe();
  }
}

TEST(AggregationStages, RepeatedRunsReuseBuffersAndGiveTheSameResult) {
  // The stages swap their output buffer with frame->cost: a second and third frame must not see
  // leftovers of the first, whatever their sizes.
  // cbca and scanline after a float stage run in place with the work buffers they keep.
  const StageRegistry registry = MakeRegistry();
  for (const std::vector<std::string>& names :
       {std::vector<std::string>{"sgm"}, {"box"}, {"cbca"}, {"scanline"}, {"box", "cbca"},
        {"box", "scanline"}, {"cbca", "scanline"}}) {
    Pipeline p;
    p.Add(registry.Create("test_census", {}));
    for (const std::string& n : names) p.Add(registry.Create(n, {}));
    p.Add(registry.Create("wta", {}));
    const std::string name = names.back() + " after " + names.front();
    cv::Mat first;
    for (int run = 0; run < 3; ++run) {
      const int w = run == 1 ? 23 : 41;  // a different size in between
      StereoFrame f;
      f.left = testing::BlockyImage(w, 17, 3, 1, 20.0f);
      f.right = testing::BlockyImage(w, 17, 3, 2, 20.0f);
      f.min_disparity = -2;
      f.max_disparity = 9;
      p.Run(Context{}, &f);
      if (run == 0) first = f.disparity.values.clone();
      if (run == 2) {
        EXPECT_EQ(cv::norm(first, f.disparity.values, cv::NORM_INF), 0.0) << name;
      }
    }
  }
}

TEST(AggregationStages, CensusSgmWtaOnKitti) {
  const std::string dir = std::string(STEREO_SHARED_DATA_DIR) + "/kitti2015/training/";
  if (!std::filesystem::exists(dir + "image_2/000046_10.png")) GTEST_SKIP() << "no shared data";
  StereoFrame f;
  f.left = Load(dir + "image_2/000046_10.png");
  f.right = Load(dir + "image_3/000046_10.png");
  f.min_disparity = 0;
  f.max_disparity = 128;
  const DisparityMap gt = io::ReadKittiDisparity(dir + "disp_occ_0/000046_10.png");
  const StageRegistry registry = MakeRegistry();
  Pipeline p;
  p.Add(registry.Create("test_census", {}));
  p.Add(registry.Create("sgm", {}));
  p.Add(registry.Create("wta", {{"subpixel", "parabola"}, {"right", "true"}}));
  p.Run(Context{}, &f);
  int n = 0, bad = 0, lr_ok = 0;
  for (int y = 0; y < gt.height(); ++y)
    for (int x = 0; x < gt.width(); ++x) {
      if (!DisparityMap::IsValid(gt.at(y, x))) continue;
      ++n;
      const float d = f.disparity.at(y, x);
      bad += !(std::fabs(d - gt.at(y, x)) <= 3.0f);
      const int xr = static_cast<int>(std::lround(x - d));
      if (DisparityMap::IsValid(d) && xr >= 0 && xr < gt.width()) {
        lr_ok += std::fabs(f.disparity_right.at(y, xr) - d) <= 1.0f;
      }
    }
  ASSERT_GT(n, 10000);
  // Census 9x7 + SGM8 + WTA gives about 6% bad pixels (> 3 px) on this pair.
  EXPECT_LT(static_cast<double>(bad) / n, 0.09);
  EXPECT_GT(static_cast<double>(lr_ok) / n, 0.85);  // both views agree on most GT pixels
}

}  // namespace
}  // namespace stereo::aggregation
