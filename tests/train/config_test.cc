// The training config reader: every field, strict keys with file:line:col, ranges, IsValid.
#include <gtest/gtest.h>

#include <string>

#include "stereo/base/error.h"
#include "stereo/nn/train/config.h"

namespace stereo::nn::train {
namespace {

constexpr const char* kFull = R"cfg(# every field
model: "lac_gwcnet(refine=dsr)"
max_disp: 32
seed: 7
iterations: 12
batch_size: 2
accumulation: 3
crop: [64, 32]
augment: {color_jitter: 0.2, asymmetric_gain: 0.1, vertical_flip: true}
optimizer: {lr: 0.002, beta1: 0.8, beta2: 0.99, eps: 1e-6, weight_decay: 0.0001}
schedule: {type: multistep, milestones: [2, 5], gamma: 0.5}
loss: {head_weights: [0.1, 0.2, 0.3], refined_weight: 2, mu: 0.5, laplace_scale: 3}
train_data:
  - synthetic: {count: 5, width: 80, height: 48, max_disparity: 10, objects: 2, noise: 0, seed: 9}
  - scenes: {path: /x, include: [A-, B-], exclude: TEST, split: train, val_every: 4}
val_data:
  - synthetic:
val_crop: [48, 32]
val_interval: 4
checkpoint_interval: 6
log_interval: 2
)cfg";

TEST(TrainConfig, ReadsEveryField) {
  const TrainConfig c = ParseTrainConfig(kFull, "c.yaml");
  EXPECT_EQ(c.model, "lac_gwcnet(refine=dsr)");
  EXPECT_EQ(c.max_disp, 32);
  EXPECT_EQ(c.seed, 7u);
  EXPECT_EQ(c.iterations, 12);
  EXPECT_EQ(c.batch_size, 2);
  EXPECT_EQ(c.accumulation, 3);
  EXPECT_EQ(c.crop_width, 64);
  EXPECT_EQ(c.crop_height, 32);
  EXPECT_DOUBLE_EQ(c.color_jitter, 0.2);
  EXPECT_DOUBLE_EQ(c.asymmetric_gain, 0.1);
  EXPECT_TRUE(c.vertical_flip);
  EXPECT_DOUBLE_EQ(c.lr, 0.002);
  EXPECT_DOUBLE_EQ(c.beta1, 0.8);
  EXPECT_DOUBLE_EQ(c.beta2, 0.99);
  EXPECT_DOUBLE_EQ(c.eps, 1e-6);
  EXPECT_DOUBLE_EQ(c.weight_decay, 1e-4);
  EXPECT_EQ(c.schedule, "multistep");
  EXPECT_EQ(c.milestones, (std::vector<int>{2, 5}));
  EXPECT_DOUBLE_EQ(c.gamma, 0.5);
  EXPECT_EQ(c.head_weights, (std::vector<double>{0.1, 0.2, 0.3}));
  EXPECT_DOUBLE_EQ(c.refined_weight, 2.0);
  EXPECT_DOUBLE_EQ(c.mu, 0.5);
  EXPECT_DOUBLE_EQ(c.laplace_scale, 3.0);
  ASSERT_EQ(c.train_data.size(), 2u);
  EXPECT_EQ(c.train_data[0].count, 5);
  EXPECT_EQ(c.train_data[0].width, 80);
  EXPECT_EQ(c.train_data[0].num_objects, 2);
  EXPECT_EQ(c.train_data[0].seed, 9u);
  EXPECT_EQ(c.train_data[1].kind, DataSourceConfig::Kind::kScenes);
  EXPECT_EQ(c.train_data[1].include, (std::vector<std::string>{"A-", "B-"}));
  EXPECT_EQ(c.train_data[1].exclude, (std::vector<std::string>{"TEST"}));
  EXPECT_EQ(c.train_data[1].split, "train");
  EXPECT_EQ(c.train_data[1].val_every, 4);
  ASSERT_EQ(c.val_data.size(), 1u);
  EXPECT_EQ(c.val_data[0].count, DataSourceConfig{}.count);
  EXPECT_EQ(c.val_crop_width, 48);
  EXPECT_EQ(c.val_interval, 4);
  EXPECT_EQ(c.checkpoint_interval, 6);
  EXPECT_EQ(c.log_interval, 2);
}

TEST(TrainConfig, JsonAndDefaults) {
  const TrainConfig c = ParseTrainConfig(
      R"({"model": "lac_gwcnet", "epochs": 2.5, "train_data": [{"synthetic": {"count": 3}}]})", "c.json");
  EXPECT_DOUBLE_EQ(c.epochs, 2.5);
  EXPECT_EQ(c.iterations, 0);
  EXPECT_EQ(c.crop_width, 512);
  EXPECT_EQ(c.crop_height, 256);
  EXPECT_EQ(c.val_crop_width, 512);  // follows crop
  EXPECT_DOUBLE_EQ(c.beta1, 0.9);
  EXPECT_DOUBLE_EQ(c.beta2, 0.999);
  EXPECT_EQ(c.schedule, "constant");
}

std::string ErrorOf(const std::string& text, const std::string& path = "c.yaml") {
  try {
    ParseTrainConfig(text, path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(TrainConfig, MistakesNameFileLineAndColumn) {
  const std::string base = "model: lac_gwcnet\niterations: 3\ntrain_data:\n  - synthetic: {count: 2}\n";
  EXPECT_EQ(ErrorOf(base + "learning_rate: 1\n").rfind("'c.yaml':5:1: unknown key 'learning_rate' in the config", 0), 0u)
      << ErrorOf(base + "learning_rate: 1\n");
  EXPECT_NE(ErrorOf(base + "optimizer: {lr: 0.1, betas: 2}\n").find("'c.yaml':5:22: unknown key 'betas' in optimizer"),
            std::string::npos)
      << ErrorOf(base + "optimizer: {lr: 0.1, betas: 2}\n");
  EXPECT_NE(ErrorOf(base + "crop: [60, 32]\n").find("'c.yaml':5:7: crop must be multiples of 16"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "batch_size: 0\n").find("'c.yaml':5:13: batch_size must be in [1, 64], got 0"), std::string::npos)
      << ErrorOf(base + "batch_size: 0\n");
  EXPECT_NE(ErrorOf(base + "batch_size: 1.5\n").find("must be an integer"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "seed: \"x\"\n").find("seed must be a number"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "schedule: {type: cosine}\n").find("must be constant, step or multistep, got 'cosine'"),
            std::string::npos);
  EXPECT_NE(ErrorOf("model: lac_gwcnet\niterations: 3\ntrain_data:\n  - imagenet: {}\n").find("'c.yaml':4:5: train_data[0]: unknown data source 'imagenet'"),
            std::string::npos)
      << ErrorOf("model: lac_gwcnet\niterations: 3\ntrain_data:\n  - imagenet: {}\n");
  EXPECT_NE(ErrorOf("model: lac_gwcnet\ntrain_data:\n  - synthetic:\n").find("iterations or epochs must be > 0"),
            std::string::npos);
  EXPECT_NE(ErrorOf("iterations: 3\ntrain_data:\n  - synthetic:\n").find("model is required"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "val_interval: 5\n").find("val_interval > 0 needs val_data"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "schedule: {type: multistep, milestones: [5, 3]}\n").find("milestones must increase"),
            std::string::npos);
  EXPECT_NE(ErrorOf(base + "  - scenes: {path: x, split: val}\n").find("split val needs val_every > 0"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "  - scenes: {path: x, split_file: s.txt}\n").find("split_file needs a split"), std::string::npos);
  EXPECT_NE(ErrorOf(base + "  - scenes: {path: x, split_file: s.txt, split: train, val_every: 2}\n")
                .find("split_file and val_every exclude each other"),
            std::string::npos);
  EXPECT_NE(ErrorOf(base + "loss: {margin: 3}\n").find("margin"), std::string::npos);
  EXPECT_NE(ErrorOf(base, "c.txt").find("must be .yaml, .yml or .json"), std::string::npos);
  EXPECT_NE(ErrorOf("{\"model\": 1,}", "c.json").find("'c.json':1:"), std::string::npos);
}

TEST(TrainConfig, MissingFileIsAnIoError) {
  EXPECT_THROW(LoadTrainConfig("/nonexistent/cfg.yaml"), IoError);
}

}  // namespace
}  // namespace stereo::nn::train
