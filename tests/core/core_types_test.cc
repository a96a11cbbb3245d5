#include <cmath>

#include <gtest/gtest.h>

#include "stereo/core/cost_volume.h"
#include "stereo/base/error.h"
#include "stereo/core/image.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"

namespace stereo {
namespace {

TEST(CostVolume, LayoutIsPixelMajorWithDisparityInnermost) {
  CostVolume v(5, 3, -2, 7, CostType::kU16, Polarity::kCost);
  EXPECT_EQ(v.max_disparity(), 5);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(v.raw()) % 64, 0u);
  v.at<uint16_t>(2, 4, 6) = 123;
  EXPECT_EQ(v.data<uint16_t>()[(2 * 5 + 4) * 7 + 6], 123);
  EXPECT_THROW(v.data<float>(), InvalidArgument);
  EXPECT_EQ(v.WorstValue(), 65535.0);
  CostVolume copy = v;
  EXPECT_EQ(copy.Get(2, 4, 6), 123.0);
}

TEST(CostVolume, ResetReusesBufferWhenLargeEnough) {
  CostVolume v(8, 8, 0, 8, CostType::kF32, Polarity::kCost);
  const void* before = v.raw();
  v.Reset(4, 4, 0, 4, CostType::kU8, Polarity::kSimilarity);
  EXPECT_EQ(v.raw(), before);
  EXPECT_THROW(v.Reset(0, 4, 0, 4, CostType::kU8, Polarity::kCost), InvalidArgument);
}

TEST(Image, SixteenBitIsScaledToEightBitRange) {
  cv::Mat m(2, 3, CV_16UC1, cv::Scalar(65535));
  const Image image = Image::FromMat(m, "test");
  EXPECT_EQ(image.source_bit_depth, 16);
  EXPECT_FLOAT_EQ(image.pixels.at<float>(1, 2), 255.0f);
  cv::Mat rgba(2, 2, CV_8UC4, cv::Scalar(10, 20, 30, 255));
  EXPECT_EQ(Image::FromMat(rgba, "rgba").channels(), 3);
  EXPECT_THROW(Image::FromMat(cv::Mat(), "empty"), InvalidArgument);
}

TEST(Image, ColourToGrayByRowsEqualsGray) {
  cv::Mat bgr(5, 7, CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3f>(y, x) = cv::Vec3f(3.0f * x, 17.0f * y, 250.0f - x * y);
  Image image;
  image.pixels = bgr;
  const cv::Mat whole = image.Gray();
  // BGR order: 0.114 B + 0.587 G + 0.299 R.
  EXPECT_NEAR(whole.at<float>(2, 3), 0.114f * 9.0f + 0.587f * 34.0f + 0.299f * 244.0f, 1e-3f);
  cv::Mat by_rows(bgr.rows, bgr.cols, CV_32FC1, cv::Scalar(-1.0f));
  Image::ColourToGray(bgr.rowRange(0, 2), by_rows.rowRange(0, 2));
  Image::ColourToGray(bgr.rowRange(2, 5), by_rows.rowRange(2, 5));
  EXPECT_EQ(cv::norm(whole, by_rows, cv::NORM_INF), 0.0);
  // A wrongly shaped output would leave the caller's rows unwritten: refused.
  cv::Mat small(2, 7, CV_32FC1);
  EXPECT_THROW(Image::ColourToGray(bgr, small), InvalidArgument);
  EXPECT_THROW(Image::ColourToGray(bgr, cv::Mat(5, 7, CV_8UC1)), InvalidArgument);
}

TEST(ParallelFor, ChunksDoNotDependOnThreadCount) {
  for (int threads : {1, 2, 3}) {
    SetNumThreads(threads);
    std::vector<int> chunk_of(103, -1);
    ParallelFor(0, 103, 10, [&](int b, int e) {
      for (int i = b; i < e; ++i) chunk_of[i] = b;
    });
    for (int i = 0; i < 103; ++i) EXPECT_EQ(chunk_of[i], i / 10 * 10);
  }
  SetNumThreads(-1);
  EXPECT_THROW(ParallelFor(0, 10, 1, [](int b, int) { if (b == 7) throw InvalidArgument("x"); }),
               InvalidArgument);
}

struct ToyOptions {
  int radius = 2;        // 0..10
  float scale = 1.5f;    // > 0
  bool flag = false;
  enum class Mode { kA, kB } mode = Mode::kA;
  bool IsValid(std::string* error) const {
    if (radius < 0 || radius > 10) { *error = "r must be in 0..10, got " + std::to_string(radius); return false; }
    return true;
  }
  static OptionsSchema<ToyOptions> Schema() {
    return OptionsSchema<ToyOptions>()
        .Int("r", &ToyOptions::radius, "radius")
        .Float("s", &ToyOptions::scale, "scale")
        .Bool("flag", &ToyOptions::flag, "a flag")
        .Choice("mode", &ToyOptions::mode, {{"a", Mode::kA}, {"b", Mode::kB}}, "mode");
  }
};

class ToyStage : public Stage {
 public:
  explicit ToyStage(const ToyOptions& o) : options_(o) {}
  std::string_view name() const override { return "toy"; }
  StageKind kind() const override { return StageKind::kOptimization; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context&, StereoFrame* f) const override {
    f->disparity = DisparityMap(f->left.width(), f->left.height());
    f->disparity.values.setTo(static_cast<float>(options_.radius));
  }
  ToyOptions options_;
};

class NeedsRight : public ToyStage {
 public:
  using ToyStage::ToyStage;
  std::string_view name() const override { return "needs_right"; }
  FieldSet inputs() const override { return kFieldDisparityRight; }
};

TEST(Registry, BuildsStagesFromKeyValuesAndRejectsBadOptions) {
  StageRegistry registry;
  registry.Register<ToyStage, ToyOptions>("toy", StageKind::kOptimization, "a toy");
  const StageInfo* info = registry.Find("toy");
  ASSERT_NE(info, nullptr);
  ASSERT_EQ(info->options.size(), 4u);
  EXPECT_EQ(info->options[0].default_value, "2");
  EXPECT_EQ(info->options[1].default_value, "1.5");
  EXPECT_EQ(info->options[3].default_value, "a");

  auto stage = registry.Create("toy", {{"r", "7"}, {"mode", "b"}});
  EXPECT_EQ(static_cast<ToyStage&>(*stage).options_.radius, 7);
  EXPECT_EQ(static_cast<ToyStage&>(*stage).options_.mode, ToyOptions::Mode::kB);

  try {
    registry.Create("toy", {{"radius", "7"}});
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.reason(), OptionError::Reason::kUnknownKey);
    EXPECT_EQ(e.key(), "radius");
  }
  try {
    registry.Create("toy", {{"r", "seven"}});
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.reason(), OptionError::Reason::kBadValue);
  }
  try {
    registry.Create("toy", {{"r", "11"}});
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.reason(), OptionError::Reason::kInvalid);
    EXPECT_NE(std::string(e.what()).find("0..10"), std::string::npos);
  }
  try {
    registry.Create("tyo", {});
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'toy'"), std::string::npos);
  }
}

TEST(Pipeline, ChecksStageOrderAndFrame) {
  Pipeline p;
  p.Add(std::make_unique<NeedsRight>(ToyOptions{}));
  try {
    p.Validate();
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("needs_right' needs disparity_right"), std::string::npos);
  }
  Pipeline ok;
  ok.Add(std::make_unique<ToyStage>(ToyOptions{}));
  StereoFrame frame;
  frame.left = Image::FromMat(cv::Mat(10, 20, CV_8UC1, cv::Scalar(0)), "l");
  frame.right = Image::FromMat(cv::Mat(10, 21, CV_8UC1, cv::Scalar(0)), "r");
  EXPECT_THROW(ok.Run(Context{}, &frame), InvalidArgument);
  frame.right = frame.left;
  frame.max_disparity = 21;
  EXPECT_THROW(ok.Run(Context{}, &frame), InvalidArgument);
  frame.max_disparity = 8;
  ok.Run(Context{}, &frame);
  EXPECT_EQ(frame.disparity.at(3, 4), 2.0f);
  ASSERT_EQ(ok.timings().size(), 1u);
}

}  // namespace
}  // namespace stereo
