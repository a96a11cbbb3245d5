// The stages through the registry and a pipeline, and the end-to-end effect of lr_check + fill on
// a hand-made scene with exact ground truth.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/refine/refine.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

TEST(RefineStages, AllRegisteredAsRefinementAndRejectBadOptions) {
  StageRegistry registry;
  RegisterRefineStages(&registry);
  for (const char* name : {"lr_check", "speckle", "fill", "region_voting", "interpolate",
                           "discontinuity", "subpixel_enhance", "median", "weighted_median"}) {
    const StageInfo* info = registry.Find(name);
    ASSERT_NE(info, nullptr) << name;
    EXPECT_EQ(info->kind, StageKind::kRefinement);
    auto stage = registry.Create(name, {});
    EXPECT_EQ(stage->name(), name);
    EXPECT_NE(stage->inputs() & kFieldDisparity, 0u);
  }
  const std::pair<const char*, OptionList> bad[] = {
      {"median", {{"k", "4"}}},           {"median", {{"k", "-3"}}},
      {"speckle", {{"size", "-1"}}},      {"speckle", {{"range", "-2"}}},
      {"lr_check", {{"max_diff", "-1"}}}, {"weighted_median", {{"r", "0"}}},
      {"weighted_median", {{"sigma_color", "0"}}}, {"region_voting", {{"tau_h", "1.5"}}},
      {"region_voting", {{"iterations", "0"}}},    {"interpolate", {{"max_steps", "0"}}},
      {"discontinuity", {{"edge_threshold", "-1"}}}};
  for (const auto& [name, options] : bad) {
    try {
      registry.Create(name, options);
      ADD_FAILURE() << name << " accepted " << options[0].first << "=" << options[0].second;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.reason(), OptionError::Reason::kInvalid) << name;
    }
  }
  EXPECT_THROW(registry.Create("fill", {{"mismatch", "cubic"}}), OptionError);
  EXPECT_EQ(registry.Find("lr_check")->options[0].default_value, "1");
}

// A fronto-parallel scene: background d = 4, a box d = 12 at x in [40, 80), y in [30, 70).
struct Scene {
  cv::Mat left_gt, right_gt, occluded;  // occluded: left pixels hidden in the right view
  Image left, right;
};

Scene MakeScene(int width, int height) {
  Scene s;
  s.left_gt = cv::Mat(height, width, CV_32FC1, cv::Scalar(4.0f));
  s.left_gt(cv::Rect(40, 30, 40, 40)).setTo(12.0f);
  // Right view by forward warping with a z-buffer (larger disparity = closer wins).
  s.right_gt = cv::Mat(height, width, CV_32FC1, cv::Scalar(4.0f));
  cv::Mat owner(height, width, CV_32SC1, cv::Scalar(-1));
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float d = s.left_gt.at<float>(y, x);
      const int xr = x - static_cast<int>(d);
      if (xr < 0) continue;
      if (owner.at<int>(y, xr) < 0 || d > s.right_gt.at<float>(y, xr)) {
        s.right_gt.at<float>(y, xr) = d;
        owner.at<int>(y, xr) = x;
      }
    }
  }
  s.occluded = cv::Mat(height, width, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int xr = x - static_cast<int>(s.left_gt.at<float>(y, x));
      s.occluded.at<unsigned char>(y, x) = xr < 0 || owner.at<int>(y, xr) != x;
    }
  }
  // Texture: left colour by scene position, so the guide is consistent with the GT.
  cv::Mat gray(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) gray.at<unsigned char>(y, x) = s.left_gt.at<float>(y, x) > 8 ? 200 : 60;
  s.left = Image::FromMat(gray, "left");
  s.right = s.left;
  return s;
}

// A frame of the scene's images with its ground truth as the disparity, range [0, 20).
StereoFrame FrameOf(const Scene& scene) {
  StereoFrame frame;
  frame.left = scene.left;
  frame.right = scene.right;
  frame.min_disparity = 0;
  frame.max_disparity = 20;
  frame.disparity.values = scene.left_gt.clone();
  return frame;
}

double BadPixelRate(const cv::Mat& estimate, const cv::Mat& gt, float threshold) {
  int bad = 0;
  for (int y = 0; y < gt.rows; ++y) {
    for (int x = 0; x < gt.cols; ++x) {
      const float e = estimate.at<float>(y, x);
      bad += !(std::fabs(e - gt.at<float>(y, x)) <= threshold);  // NaN counts as bad
    }
  }
  return static_cast<double>(bad) / gt.total();
}

// The Mei chain's stages keep their work buffers between frames: a stage that ran on frames of
// other sizes must give exactly what a fresh stage gives.
TEST(RefineStages, ReusedStagesGiveTheResultsOfFreshOnes) {
  auto make_frame = [](int w, int h, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    StereoFrame frame = FrameOf(MakeScene(w, h));
    frame.outliers = cv::Mat(h, w, CV_8UC1, cv::Scalar(kConsistent));
    frame.cost = CostVolume(w, h, 0, 20, CostType::kF32, Polarity::kCost);
    float* c = frame.cost.data<float>();
    for (size_t i = 0; i < frame.cost.num_elements(); ++i) c[i] = static_cast<float>(unit(rng));
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const double u = unit(rng);
        if (u < 0.15) {
          frame.disparity.at(y, x) = DisparityMap::kInvalid;
          frame.outliers.at<unsigned char>(y, x) = u < 0.07 ? kOcclusion : kMismatch;
        } else if (u < 0.2) {
          frame.disparity.at(y, x) += 3.0f;  // an edge for discontinuity to move
        }
      }
    }
    return frame;
  };
  StageRegistry registry;
  RegisterRefineStages(&registry);
  for (const char* name : {"region_voting", "interpolate", "discontinuity"}) {
    auto reused = registry.Create(name, {});
    for (const auto& [w, h] : {std::pair{97, 81}, std::pair{85, 74}, std::pair{97, 81}}) {
      StereoFrame a = make_frame(w, h, 5), b = make_frame(w, h, 5);
      const cv::Mat input = a.disparity.values.clone();
      reused->Run(Context{}, &a);
      int changed = 0;  // the stage did something (NaN = NaN)
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          const float before = input.at<float>(y, x), after = a.disparity.at(y, x);
          changed += !(before == after || (std::isnan(before) && std::isnan(after)));
        }
      }
      EXPECT_GT(changed, 10) << name;
      registry.Create(name, {})->Run(Context{}, &b);
      EXPECT_EQ(cv::norm(a.disparity.values, b.disparity.values, cv::NORM_INF), 0.0) << name;
      EXPECT_EQ(testing::CountNan(a.disparity.values), testing::CountNan(b.disparity.values)) << name;
      EXPECT_EQ(cv::norm(a.outliers, b.outliers, cv::NORM_INF), 0.0) << name;
    }
  }
}

TEST(RefineStages, LrCheckPlusFillLowersTheErrorOfANoisyDisparity) {
  const Scene scene = MakeScene(131, 97);
  // WTA-like estimate: right in most places, 8% random outliers, and occluded pixels "matched"
  // to the foreground (a typical fattening error).
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_int_distribution<int> wrong(0, 19);
  StereoFrame frame = FrameOf(scene);
  frame.disparity_right.values = scene.right_gt.clone();
  for (int y = 0; y < 97; ++y) {
    for (int x = 0; x < 131; ++x) {
      if (scene.occluded.at<unsigned char>(y, x)) frame.disparity.at(y, x) = 12.0f;
      if (unit(rng) < 0.08) frame.disparity.at(y, x) = static_cast<float>(wrong(rng));
      if (unit(rng) < 0.08) frame.disparity_right.at(y, x) = static_cast<float>(wrong(rng));
    }
  }
  const double before = BadPixelRate(frame.disparity.values, scene.left_gt, 1.0f);

  StageRegistry registry;
  RegisterRefineStages(&registry);
  // (A Pipeline insists on a stage that produces the disparity, so the stages run directly.)
  registry.Create("lr_check", {})->Run(Context{}, &frame);
  registry.Create("fill", {})->Run(Context{}, &frame);
  const double after = BadPixelRate(frame.disparity.values, scene.left_gt, 1.0f);
  EXPECT_GT(before, 0.10);
  EXPECT_LT(after, 0.03);
  EXPECT_LT(after, 0.25 * before);
  EXPECT_EQ(testing::CountNan(frame.disparity.values), 0);
  // Occluded pixels are mostly classified occlusion (some are claimed as mismatches by random
  // right-map outliers within max_diff, ~20% here); rejected visible pixels are mismatches.
  int occlusion_hits = 0, occluded = 0, mismatch_hits = 0, rejected_visible = 0;
  for (int y = 0; y < 97; ++y) {
    for (int x = 8; x < 131; ++x) {  // x < 8: also outside the right image
      const int cls = frame.outliers.at<unsigned char>(y, x);
      if (scene.occluded.at<unsigned char>(y, x)) {
        ++occluded;
        occlusion_hits += cls == kOcclusion;
      } else if (cls != kConsistent) {
        ++rejected_visible;
        mismatch_hits += cls == kMismatch;
      }
    }
  }
  ASSERT_EQ(occluded, 320);
  EXPECT_GT(occlusion_hits, 0.6 * occluded);
  ASSERT_GT(rejected_visible, 1000);
  EXPECT_GT(mismatch_hits, 0.9 * rejected_visible);
  std::printf("bad-1 rate: %.4f before, %.4f after lr_check + fill; occlusions found %d/%d, "
              "mismatches %d/%d\n", before, after, occlusion_hits, occluded, mismatch_hits,
              rejected_visible);
}

}  // namespace
}  // namespace stereo::refine
