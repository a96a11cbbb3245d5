// Training data: sample order, crops, augmentation and preprocessing against a direct
// recomputation, and the scene filters / splits on ../shared/data.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "stereo/base/error.h"
#include "stereo/nn/train/data.h"

namespace stereo::nn::train {
namespace {

DataSourceConfig Synthetic(int count, int w, int h) {
  DataSourceConfig s;
  s.count = count;
  s.width = w;
  s.height = h;
  s.max_disparity = 10;
  return s;
}

TEST(TrainData, EpochOrderIsASeededPermutation) {
  const auto a = EpochOrder(3, 0, 37), b = EpochOrder(3, 0, 37), c = EpochOrder(3, 1, 37), d = EpochOrder(4, 0, 37);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_NE(a, d);
  std::vector<int64_t> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  for (int64_t i = 0; i < 37; ++i) EXPECT_EQ(sorted[i], i);
  // Uniform enough: over many epochs every pair lands first about equally often.
  std::vector<int> first(5, 0);
  for (int e = 0; e < 5000; ++e) ++first[EpochOrder(1, e, 5)[0]];
  for (int f : first) EXPECT_NEAR(f, 1000, 120);
}

// Sample k recomputed from the pair without the stream's code path for the crop.
TEST(TrainData, CropsMatchThePairAndArePreprocessedLikeTheOfficialCode) {
  PairSet pairs({Synthetic(3, 53, 37)}, 32, 16);
  SampleStream stream(&pairs, 11, 32, 16, AugmentOptions{});
  const Batch b = stream.Make(4, 2);
  ASSERT_EQ(b.left.shape(), (Shape{2, 3, 16, 32}));
  ASSERT_EQ(b.gt.shape(), (Shape{2, 16, 32}));
  const float mean[3] = {0.485f, 0.456f, 0.406f}, stdv[3] = {0.229f, 0.224f, 0.225f};
  for (int s = 0; s < 2; ++s) {
    const int64_t k = 4 + s;
    const size_t index = static_cast<size_t>(EpochOrder(11, k / 3, 3)[k % 3]);
    const Pair& p = pairs.Get(index);
    EXPECT_EQ(b.names[s], p.name);
    // Find the crop offset by matching the GT and the left image (the offset is random).
    int found = 0;
    for (int y0 = 0; y0 + 16 <= p.height; ++y0) {
      for (int x0 = 0; x0 + 32 <= p.width; ++x0) {
        bool same = true;
        for (int y = 0; y < 16 && same; ++y) {
          for (int x = 0; x < 32 && same; ++x) {
            const size_t src = static_cast<size_t>(y0 + y) * p.width + x0 + x;
            same = b.gt.Get((s * 16 + y) * 32 + x) == p.gt[src];
            for (int c = 0; c < 3 && same; ++c) {
              const float l = (p.left[src * 3 + c] / 255.0f - mean[c]) / stdv[c];
              const float r = (p.right[src * 3 + c] / 255.0f - mean[c]) / stdv[c];
              same = std::fabs(b.left.Get(((s * 3 + c) * 16 + y) * 32 + x) - l) < 1e-5 &&
                     std::fabs(b.right.Get(((s * 3 + c) * 16 + y) * 32 + x) - r) < 1e-5;
            }
          }
        }
        found += same;
      }
    }
    EXPECT_EQ(found, 1) << "sample " << k;
  }
  // Deterministic: the same samples again, from a fresh stream.
  SampleStream again(&pairs, 11, 32, 16, AugmentOptions{});
  const Batch c = again.Make(5, 1);
  for (int64_t i = 0; i < c.left.numel(); ++i) ASSERT_EQ(c.left.Get(i), b.left.Get(c.left.numel() + i));
}

TEST(TrainData, AugmentationGainsFlipAndJitter) {
  PairSet pairs({Synthetic(2, 32, 16)}, 32, 16);  // crop = image: offset 0
  const Batch plain = SampleStream(&pairs, 5, 32, 16, AugmentOptions{}).Make(0, 8);
  const Batch gain = SampleStream(&pairs, 5, 32, 16, AugmentOptions{0.0, 0.3, false}).Make(0, 8);
  const Batch flip = SampleStream(&pairs, 5, 32, 16, AugmentOptions{0.0, 0.0, true}).Make(0, 8);
  const Batch jitter = SampleStream(&pairs, 5, 32, 16, AugmentOptions{0.3, 0.0, false}).Make(0, 8);
  int flipped = 0;
  for (int s = 0; s < 8; ++s) {
    const int64_t img = 3 * 16 * 32, off = s * img;
    bool left_same = true, right_same = true, jitter_left_same = true;
    for (int64_t i = 0; i < img; ++i) {
      left_same = left_same && gain.left.Get(off + i) == plain.left.Get(off + i);
      right_same = right_same && gain.right.Get(off + i) == plain.right.Get(off + i);
      jitter_left_same = jitter_left_same && jitter.left.Get(off + i) == plain.left.Get(off + i);
    }
    EXPECT_TRUE(left_same) << "the asymmetric gain touches the right image only";
    EXPECT_FALSE(right_same);
    EXPECT_FALSE(jitter_left_same);
    bool is_flipped = true, is_same = true;
    for (int y = 0; y < 16; ++y) {
      for (int x = 0; x < 32; ++x) {
        const double g = flip.gt.Get((s * 16 + y) * 32 + x);
        is_flipped = is_flipped && g == plain.gt.Get((s * 16 + 15 - y) * 32 + x);
        is_same = is_same && g == plain.gt.Get((s * 16 + y) * 32 + x);
      }
    }
    EXPECT_TRUE(is_flipped || is_same);
    flipped += is_flipped && !is_same;
  }
  EXPECT_GT(flipped, 0);
  EXPECT_LT(flipped, 8);
}

TEST(TrainData, TooSmallPairsAndEmptySourcesAreErrors) {
  EXPECT_THROW(PairSet({Synthetic(2, 32, 16)}, 64, 16), InvalidArgument);
  DataSourceConfig scenes;
  scenes.kind = DataSourceConfig::Kind::kScenes;
  scenes.path = "/nonexistent/data";
  EXPECT_THROW(PairSet({scenes}, 32, 16), InvalidArgument);
}

TEST(TrainData, SceneFiltersAndSplitsOnSharedData) {
  const std::string root = STEREO_SHARED_DATA_DIR;
  if (!std::filesystem::exists(root + "/sceneflow")) GTEST_SKIP() << "no " << root;
  DataSourceConfig s;
  s.kind = DataSourceConfig::Kind::kScenes;
  s.path = root + "/sceneflow";
  const size_t all = PairSet({s}, 64, 32).size();
  ASSERT_GE(all, 1u);
  s.include = {"A-0032-0006"};
  PairSet one({s}, 64, 32);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_NE(one.name(0).find("A-0032-0006"), std::string::npos);
  const Pair& p = one.Get(0);
  EXPECT_EQ(static_cast<size_t>(p.width) * p.height * 3, p.left.size());
  s.include.clear();
  s.exclude = {"A-0032-0006"};
  if (all > 1) {
    EXPECT_EQ(PairSet({s}, 64, 32).size(), all - 1);
  }
  s.exclude.clear();
  s.val_every = 2;
  s.split = "train";
  const size_t train = all > 1 ? PairSet({s}, 64, 32).size() : 0;
  s.split = "val";
  const size_t val = PairSet({s}, 64, 32).size();
  if (all > 1) {
    EXPECT_EQ(train + val, all);
  }
  EXPECT_EQ(val, (all + 1) / 2);
}

// A split file keeps exactly the scenes of its label (datasets/splits/preset_tuning.txt: the
// learned_cost training data) and names a missing label.
TEST(TrainData, SplitFileKeepsTheLabelledScenes) {
  const std::string root = STEREO_SHARED_DATA_DIR;
  if (!std::filesystem::exists(root + "/sceneflow")) GTEST_SKIP() << "no " << root;
  DataSourceConfig s;
  s.kind = DataSourceConfig::Kind::kScenes;
  s.path = root;
  s.split_file = std::string(STEREO_SHARED_DATA_DIR) + "/../../wt_split_test_nonexistent.txt";
  s.split = "train";
  EXPECT_THROW(PairSet({s}, 64, 32), IoError);
  const std::string file = (std::filesystem::temp_directory_path() / "stereo_split_test.txt").string();
  {
    std::ofstream out(file);
    out << "# two scenes\ntrain sceneflow/RGB_cleanpass/A-0032-0006\nheld_out sceneflow/RGB_cleanpass/A-0000-0006\n";
  }
  s.split_file = file;
  PairSet train({s}, 64, 32);
  ASSERT_EQ(train.size(), 1u);
  EXPECT_EQ(train.name(0), "sceneflow/RGB_cleanpass/A-0032-0006");
  s.split = "held_out";
  PairSet held({s}, 64, 32);
  ASSERT_EQ(held.size(), 1u);
  EXPECT_EQ(held.name(0), "sceneflow/RGB_cleanpass/A-0000-0006");
  s.split = "val";
  try {
    PairSet({s}, 64, 32);
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("no scene labelled 'val' (labels: held_out, train)"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace stereo::nn::train
