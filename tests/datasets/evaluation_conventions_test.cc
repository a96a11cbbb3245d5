// What the loaders pass on to the metrics for benchmark-exact figures: the MiddEval3 resolution
// (full-resolution pixels) and calib isint, and KITTI's disp_noc values (the devkits score the
// non-occluded figures against them). Fixture trees in a temp folder, no shared data needed.
#include <cmath>

#include <gtest/gtest.h>

#include "fixture_tree.h"
#include "stereo/base/error.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets {
namespace {

using namespace testing;  // NOLINT: fixture writers

// A Middlebury 2014 scene folder with a calib.txt whose width / ndisp / isint are given.
void WriteScene(const fs::path& dir, const SyntheticPair& p, int calib_width, int ndisp, const std::string& isint) {
  WriteU8(dir / "im0.png", p.left.ToU8());
  WriteU8(dir / "im1.png", p.right.ToU8());
  WritePfmGt(dir / "disp0GT.pfm", p.ground_truth);
  WriteText(dir / "calib.txt", "cam0=[100 0 40; 0 100 30; 0 0 1]\ncam1=[100 0 40; 0 100 30; 0 0 1]\ndoffs=0\n"
                               "baseline=100\nwidth=" + std::to_string(calib_width) + "\nheight=" +
                                   std::to_string(p.left.height()) + "\nndisp=" + std::to_string(ndisp) + "\n" + isint);
}

SceneRef Only(const fs::path& dir) {
  const std::vector<SceneRef> refs = DiscoverScenes(dir.string());
  EXPECT_EQ(refs.size(), 1u) << dir;
  return refs.empty() ? SceneRef() : refs.front();
}

TEST(EvaluationConventions, Middlebury2014ResolutionFromTheSplitOrTheCalibWidth) {
  TempDir tmp;
  const SyntheticPair p = MakePair(83, 61, 3, 2.0f, 12.0f, 5);
  const int w = p.left.width();
  WriteScene(tmp.path() / "trainingQ" / "A", p, w, 20, "isint=0\n");
  WriteScene(tmp.path() / "testH" / "A", p, w, 20, "");
  WriteScene(tmp.path() / "trainingF" / "A", p, w, 20, "");
  WriteScene(tmp.path() / "plain" / "A", p, w, 20, "");
  WriteScene(tmp.path() / "fullcalib4" / "A", p, 4 * w + 2, 81, "");  // Q images, F calib (rounded size)
  WriteScene(tmp.path() / "fullcalib2" / "A", p, 2 * w, 40, "");
  WriteScene(tmp.path() / "oddcalib" / "A", p, 3 * w, 60, "");         // not 2 or 4: taken as is
  struct Case { const char* folder; int scale; int max_disparity; };
  for (const Case& c : {Case{"trainingQ", 4, 20}, Case{"testH", 2, 20}, Case{"trainingF", 1, 20},
                        Case{"plain", 1, 20}, Case{"fullcalib4", 4, 21}, Case{"fullcalib2", 2, 20},
                        Case{"oddcalib", 1, 60}}) {
    SCOPED_TRACE(c.folder);
    const SceneRef ref = Only(tmp.path() / c.folder);
    EXPECT_EQ(ref.kind, DatasetKind::kMiddlebury2014);
    EXPECT_EQ(ref.full_resolution_scale, c.scale);
    EXPECT_EQ(ref.max_disparity, c.max_disparity);  // ndisp / scale, rounded up, for a full calib
    EXPECT_FALSE(ref.round_estimates);
    const Scene scene = LoadScene(ref);
    EXPECT_EQ(MetricsOptionsOf(scene).error_scale, static_cast<float>(c.scale));
  }
}

TEST(EvaluationConventions, IsintRoundsEstimatesAndOtherValuesAreNamed) {
  TempDir tmp;
  const SyntheticPair p = MakePair(41, 33, 3, 1.0f, 8.0f, 6);
  WriteScene(tmp.path() / "trainingQ" / "Int", p, p.left.width(), 12, "isint=1\n");
  const SceneRef ref = Only(tmp.path() / "trainingQ" / "Int");
  EXPECT_TRUE(ref.round_estimates);
  const Scene scene = LoadScene(ref);
  const metrics::MetricsOptions options = MetricsOptionsOf(scene);
  EXPECT_TRUE(options.round_estimates);
  // GT + 0.375 everywhere: 0.375 Q px = 1.5 full px without rounding, 0 after it.
  DisparityMap estimate;
  estimate.values = scene.ground_truth.values + 0.375f;
  EXPECT_NEAR(metrics::Evaluate(estimate, scene.ground_truth, EvaluationMasksOf(scene), options).all.epe, 0.0, 1e-9);
  metrics::MetricsOptions unrounded = options;
  unrounded.round_estimates = false;
  EXPECT_NEAR(metrics::Evaluate(estimate, scene.ground_truth, {}, unrounded).all.epe, 1.5, 1e-5);

  WriteScene(tmp.path() / "bad" / "trainingQ" / "Int", p, p.left.width(), 12, "isint=2\n");
  try {
    DiscoverScenes((tmp.path() / "bad").string());
    ADD_FAILURE() << "isint=2 accepted";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("isint"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("calib.txt"), std::string::npos) << e.what();
  }
}

TEST(EvaluationConventions, KittiNocFiguresUseDispNocValues) {
  TempDir tmp;
  const SyntheticPair p = MakePair(71, 29, 3, 3.0f, 20.0f, 7);
  const fs::path split = tmp.path() / "kitti2015" / "training";
  WriteU8(split / "image_2" / "000003_10.png", p.left.ToU8());
  WriteU8(split / "image_3" / "000003_10.png", p.right.ToU8());
  WriteKittiGt(split / "disp_occ_0" / "000003_10.png", p.ground_truth);
  // disp_noc_0: the visible pixels, 0.5 px further than disp_occ (the real files differ a little).
  DisparityMap noc;
  noc.values = p.ground_truth.values + 0.5f;
  noc.values.setTo(DisparityMap::kInvalid, p.nonoccluded == 0);
  WriteKittiGt(split / "disp_noc_0" / "000003_10.png", noc);
  const Scene scene = LoadScene(Only(split));
  ASSERT_FALSE(scene.ground_truth_nonoccluded.empty());
  EXPECT_EQ(cv::countNonZero(scene.nonoccluded), cv::countNonZero(p.nonoccluded));
  const metrics::EvaluationMasks masks = EvaluationMasksOf(scene);
  ASSERT_FALSE(masks.nonoccluded_ground_truth.empty());
  const metrics::SceneMetrics m = metrics::Evaluate(scene.ground_truth, scene.ground_truth, masks, MetricsOptionsOf(scene));
  EXPECT_NEAR(m.all.epe, 0.0, 1e-9);
  EXPECT_NEAR(m.nonoccluded.epe, 0.5, 1e-6);  // against disp_noc's values, not disp_occ's
  EXPECT_NEAR(m.sparse_nonoccluded.epe, 0.5, 1e-6);
  EXPECT_NEAR(m.occluded.epe, 0.0, 1e-9);
}

}  // namespace
}  // namespace stereo::datasets
