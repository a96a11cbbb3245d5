// RunTiled (stereo/core/tiling.h): tiled vs untiled runs, automatic band heights from the memory
// budget, and `stereo match --tile`.
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "run_cli.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/spec.h"
#include "stereo/core/tiling.h"
#include "stereo/datasets/synthetic.h"
#include "stereo/stages/builtin.h"

namespace stereo {
namespace {

datasets::SyntheticPair Pair(int width = 131, int height = 97) {
  datasets::SyntheticOptions options;
  options.width = width;
  options.height = height;
  options.seed = 7;
  options.max_disparity = 20.0f;
  return datasets::MakeSyntheticPair(options);
}

StereoFrame Frame(const datasets::SyntheticPair& pair, int num_disparities = 24) {
  StereoFrame frame;
  frame.left = pair.left;
  frame.right = pair.right;
  frame.min_disparity = 0;
  frame.max_disparity = num_disparities;
  return frame;
}

Pipeline Build(const std::string& spec) {
  RegisterBuiltinStages();
  return BuildPipeline(ParsePipelineSpec(spec), StageRegistry::Global());
}

// Same value bit for bit, NaN equal to NaN.
bool Same(float a, float b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

int CountDifferent(const cv::Mat& a, const cv::Mat& b) {
  int n = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) n += Same(a.at<float>(y, x), b.at<float>(y, x)) ? 0 : 1;
  }
  return n;
}

// Rows of `height` that are band seams (first central row of every band but the first) for
// the even layout RunTiled uses.
std::vector<int> Seams(int height, int band_rows) {
  const int bands = (height + band_rows - 1) / band_rows;
  std::vector<int> seams;
  for (int i = 1; i < bands; ++i) seams.push_back(height * i / bands);
  return seams;
}

int DistanceToSeam(int y, const std::vector<int>& seams) {
  int best = 1 << 20;
  // A seam at row s splits rows s-1 and s: distance 0 for both.
  for (int s : seams) best = std::min(best, y >= s ? y - s : s - 1 - y);
  return best;
}

TEST(TilingOptions, RejectsNegativeValues) {
  std::string error;
  TilingOptions options;
  EXPECT_TRUE(options.IsValid(&error));
  options.band_rows = -1;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("band_rows"), std::string::npos) << error;
  options.band_rows = 4;
  options.overlap_rows = -2;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("-2"), std::string::npos) << error;
}

TEST(AutoBandRows, FollowsTheBudget) {
  const size_t per_row = EstimateBytesPerRow(100, 16);
  EXPECT_EQ(per_row, 100u * (16u * 4u + 32u));
  EXPECT_EQ(AutoBandRows(100, 50, 16, 0, 8), 50);                  // no budget: one band
  EXPECT_EQ(AutoBandRows(100, 50, 16, per_row * 50, 8), 50);       // everything fits
  EXPECT_EQ(AutoBandRows(100, 50, 16, per_row * 30 + 5, 8), 14);   // 30 rows - 2 x 8 overlap
  EXPECT_EQ(AutoBandRows(100, 50, 16, per_row * 17, 8), 1);
  try {
    AutoBandRows(100, 50, 16, per_row * 16, 8);
    FAIL() << "expected ResourceError";
  } catch (const ResourceError& e) {
    // A library message: it names the overlap, not a command-line flag (the CLI adds those).
    EXPECT_NE(std::string(e.what()).find("lower the overlap"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
  }
}

// A local pipeline (pixelwise cost, 7x7 box, WTA): with an overlap of at least the box radius
// every pixel equals the untiled result; without overlap only rows next to seams may differ.
TEST(RunTiled, LocalPipelineExactAwayFromSeams) {
  const auto pair = Pair();
  Pipeline pipeline = Build("ad > box(r=3) > wta");
  StereoFrame full = Frame(pair);
  pipeline.Run(Context{}, &full);

  TilingOptions options;
  options.band_rows = 20;
  options.overlap_rows = 3;
  StereoFrame tiled = Frame(pair);
  const TilingReport report = RunTiled(pipeline, Context{}, &tiled, options);
  EXPECT_EQ(report.num_bands, 5);
  EXPECT_EQ(report.band_rows, 20);
  ASSERT_EQ(tiled.disparity.values.size(), full.disparity.values.size());
  EXPECT_EQ(CountDifferent(tiled.disparity.values, full.disparity.values), 0);

  options.overlap_rows = 0;
  StereoFrame cut = Frame(pair);
  RunTiled(pipeline, Context{}, &cut, options);
  const std::vector<int> seams = Seams(97, 20);
  int near_seams = 0;
  for (int y = 0; y < 97; ++y) {
    for (int x = 0; x < 131; ++x) {
      if (Same(cut.disparity.at(y, x), full.disparity.at(y, x))) continue;
      EXPECT_LT(DistanceToSeam(y, seams), 3) << "row " << y << " x " << x;
      ++near_seams;
    }
  }
  EXPECT_GT(near_seams, 0) << "without overlap the box window is cut at seams, so some pixel must differ";
}

TEST(RunTiled, SgmDiffersOnlyInFewPixels) {
  const auto pair = Pair();
  Pipeline pipeline = Build("census > sgm(paths=8) > wta(subpixel=parabola,right=true) > lr_check");
  StereoFrame full = Frame(pair);
  pipeline.Run(Context{}, &full);
  TilingOptions options;
  options.band_rows = 32;
  options.overlap_rows = 16;
  StereoFrame tiled = Frame(pair);
  const TilingReport report = RunTiled(pipeline, Context{}, &tiled, options);
  EXPECT_EQ(report.num_bands, 4);
  const int different = CountDifferent(tiled.disparity.values, full.disparity.values);
  // Paths restart at band edges 16 rows outside the kept rows; their influence has mostly decayed.
  EXPECT_LT(different, 131 * 97 / 200) << different << " pixels differ";
  std::printf("sgm tiled (4 bands, overlap 16): %d of %d pixels differ from untiled\n", different, 131 * 97);
  EXPECT_LT(CountDifferent(tiled.disparity_right.values, full.disparity_right.values), 131 * 97 / 200);
  ASSERT_FALSE(tiled.outliers.empty());
  EXPECT_EQ(tiled.outliers.rows, 97);
  EXPECT_EQ(tiled.outliers.type(), full.outliers.type());
}

TEST(RunTiled, DeterministicAcrossThreadCounts) {
  const auto pair = Pair();
  Pipeline pipeline = Build("census > sgm(paths=8) > wta(subpixel=parabola)");
  TilingOptions options;
  options.band_rows = 25;
  options.overlap_rows = 8;
  Context one, two;
  one.num_threads = 1;
  two.num_threads = 2;
  StereoFrame a = Frame(pair), b = Frame(pair);
  RunTiled(pipeline, one, &a, options);
  RunTiled(pipeline, two, &b, options);
  EXPECT_EQ(CountDifferent(a.disparity.values, b.disparity.values), 0);
}

TEST(RunTiled, AutoFitsABudgetTheFullVolumeExceeds) {
  const auto pair = Pair();
  Pipeline pipeline = Build("census > sgm(paths=8) > wta");
  Context context;
  // Below the fused one-pass state plus descriptors: 599 KiB (97 rows of 4224 packed bytes, 199 KiB
  // of descriptors).
  context.max_memory_bytes = 500 * 1024;
  StereoFrame full = Frame(pair);
  EXPECT_THROW(pipeline.Run(context, &full), ResourceError);

  TilingOptions options;
  options.overlap_rows = 8;
  StereoFrame tiled = Frame(pair);
  const TilingReport report = RunTiled(pipeline, context, &tiled, options);
  EXPECT_GT(report.num_bands, 1);
  std::printf("500 KiB budget: %d bands of %d rows after %d attempt(s)\n", report.num_bands, report.band_rows,
              report.attempts);
  EXPECT_EQ(tiled.disparity.height(), 97);
  EXPECT_GT(tiled.disparity.Density(), 0.9);
  // The automatic layout is an ordinary layout: forcing its band height reproduces it exactly.
  options.band_rows = report.band_rows;
  StereoFrame again = Frame(pair);
  const TilingReport forced_report = RunTiled(pipeline, context, &again, options);
  EXPECT_EQ(forced_report.num_bands, report.num_bands);
  EXPECT_EQ(CountDifferent(again.disparity.values, tiled.disparity.values), 0);

  // A forced band height that does not fit is not silently shrunk.
  options.band_rows = 97;
  StereoFrame forced = Frame(pair);
  EXPECT_THROW(RunTiled(pipeline, context, &forced, options), ResourceError);
}

TEST(RunTiled, SmallImageIsOneBand) {
  const auto pair = Pair(40, 20);
  Pipeline pipeline = Build("ad > box(r=1) > wta");
  StereoFrame frame = Frame(pair, 16);
  const TilingReport report = RunTiled(pipeline, Context{}, &frame, TilingOptions{});
  EXPECT_EQ(report.num_bands, 1);
  EXPECT_EQ(report.band_rows, 20);
  EXPECT_EQ(report.timings.size(), 3u);
}

TEST(MatchTile, BudgetErrorSuggestsTileAndAutoSucceeds) {
  reliability::ScratchDir dir;
  const auto pair = Pair();
  io::WriteImage(dir / "left.png", pair.left.ToU8());
  io::WriteImage(dir / "right.png", pair.right.ToU8());
  const std::vector<std::string> base = {"match", "left.png", "right.png", "-p", "census > sgm > wta",
                                         "--max-disp", "24", "--max-memory", "500k", "-o", "d.pfm"};
  auto r = reliability::RunCli(base, dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("--tile auto"), std::string::npos) << r.err;
  EXPECT_EQ(reliability::ListTree(dir.path()).size(), 2u);

  std::vector<std::string> tiled = base;
  tiled.insert(tiled.end(), {"--tile", "auto", "--tile-overlap", "8"});
  r = reliability::RunCli(tiled, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("band(s)"), std::string::npos) << r.out;
  const DisparityMap d = io::ReadDisparity(dir / "d.pfm");
  EXPECT_EQ(d.height(), 97);

  std::vector<std::string> bad = base;
  bad.insert(bad.end(), {"--tile", "0"});
  r = reliability::RunCli(bad, dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--tile"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace stereo
