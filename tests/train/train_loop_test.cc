// The training loop end to end on tiny configs (64x32 crops, 16 disparities): the loss and the
// validation EPE fall, --resume continues bit-identically, and exported weights load into the
// lac_gwcnet stage.
#include <gtest/gtest.h>

#include <atomic>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/models/lac_gwcnet.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/nn/train/trainer.h"
#include "stereo/stages/builtin.h"

namespace stereo::nn::train {
namespace {

namespace fs = std::filesystem;

class TrainLoop : public ::testing::Test {
 protected:
  void SetUp() override {
    RegisterBuiltinStages();
    dir_ = fs::temp_directory_path() / ("stereo_train_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static TrainConfig Tiny(const std::string& model, int64_t iterations) {
    const std::string text = "model: \"" + model + "\"\nmax_disp: 16\nseed: 5\niterations: " +
                             std::to_string(iterations) +
                             "\nbatch_size: 1\ncrop: [64, 32]\n"
                             "augment: {color_jitter: 0.1, asymmetric_gain: 0.05, vertical_flip: true}\n"
                             "train_data:\n  - synthetic: {count: 6, width: 80, height: 40, max_disparity: 12, seed: 1}\n"
                             "val_data:\n  - synthetic: {count: 2, width: 64, height: 32, max_disparity: 12, seed: 900}\n"
                             "val_crop: [64, 32]\n";
    return ParseTrainConfig(text, "tiny.yaml");
  }
  std::string Out(const std::string& name) const { return (dir_ / name).string(); }
  // Options writing to Out(name), without a progress bar.
  TrainOptions Quiet(const std::string& name) const {
    TrainOptions options;
    options.out_dir = Out(name);
    options.progress = false;
    return options;
  }

  fs::path dir_;
};

// Every tensor of two checkpoints (model weights, BN buffers, Adam moments and step), bitwise.
void ExpectSameCheckpoint(const std::string& a, const std::string& b) {
  const SafetensorsContent x = ReadSafetensors(a), y = ReadSafetensors(b);
  ASSERT_EQ(x.tensors.size(), y.tensors.size());
  int compared = 0;
  for (const auto& [key, t] : x.tensors) {
    auto it = y.tensors.find(key);
    ASSERT_NE(it, y.tensors.end()) << key;
    ASSERT_EQ(t.shape(), it->second.shape()) << key;
    ASSERT_EQ(std::memcmp(t.raw(), it->second.raw(), t.nbytes()), 0) << key << " differs";
    ++compared;
  }
  EXPECT_GT(compared, 100);
  EXPECT_EQ(x.metadata.at("iteration"), y.metadata.at("iteration"));
}

TEST_F(TrainLoop, ResumeContinuesBitIdentically) {
  TrainConfig config = Tiny("lac_gwcnet(refine=csr)", 3);
  config.checkpoint_interval = 1;
  Communicator single;
  TrainOptions straight = Quiet("straight");
  const TrainResult full = RunTraining(config, straight, &single);
  ASSERT_EQ(full.losses.size(), 3u);

  TrainOptions first = straight;
  first.out_dir = Out("resumed");
  first.stop_after = 1;  // "interrupted" after iteration 1
  const TrainResult part1 = RunTraining(config, first, &single);
  ASSERT_EQ(part1.last_iteration, 1);
  ExpectSameCheckpoint(part1.last_checkpoint, Out("straight") + "/checkpoint_1.safetensors");
  // An interrupt (Ctrl-C sets the flag) during iteration 1 stops there with the same checkpoint.
  std::atomic<bool> flag{true};
  TrainOptions interrupted = straight;
  interrupted.out_dir = Out("interrupted");
  interrupted.interrupt = &flag;
  const TrainResult stopped = RunTraining(config, interrupted, &single);
  EXPECT_TRUE(stopped.interrupted);
  EXPECT_FALSE(full.interrupted || part1.interrupted);
  ASSERT_EQ(stopped.last_iteration, 1);
  ExpectSameCheckpoint(stopped.last_checkpoint, part1.last_checkpoint);
  TrainOptions second = straight;
  second.out_dir = Out("resumed");
  second.resume = part1.last_checkpoint;
  const TrainResult part2 = RunTraining(config, second, &single);
  ASSERT_EQ(part2.first_iteration, 1);
  ASSERT_EQ(part2.losses.size(), 2u);
  EXPECT_EQ(part2.losses[0], full.losses[1]);
  EXPECT_EQ(part2.losses[1], full.losses[2]);
  ExpectSameCheckpoint(part2.last_checkpoint, full.last_checkpoint);
  // The log of the resumed run holds every iteration once, as the straight one.
  auto lines = [](const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    for (std::string l; std::getline(in, l);) out.push_back(l.substr(0, l.find(',')));
    return out;
  };
  EXPECT_EQ(lines(Out("resumed") + "/log.csv"), lines(Out("straight") + "/log.csv"));
  EXPECT_TRUE(fs::exists(Out("resumed") + "/curves.png"));

  // A checkpoint of another model or seed is refused with the reason.
  TrainConfig other = config;
  other.seed = 6;
  try {
    RunTraining(other, second, &single);
    ADD_FAILURE() << "resumed with another seed";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("the seed was 5, now 6"), std::string::npos) << e.what();
  }
}

TEST_F(TrainLoop, ResultsDoNotDependOnTheThreadCount) {
  TrainConfig config = Tiny("lac_gwcnet(refine=dsr)", 2);
  config.val_data.clear();
  Communicator single;
  TrainOptions options;
  options.progress = false;
  const int before = NumThreads();
  SetNumThreads(1);
  options.out_dir = Out("t1");
  const TrainResult one = RunTraining(config, options, &single);
  SetNumThreads(2);
  options.out_dir = Out("t2");
  const TrainResult two = RunTraining(config, options, &single);
  SetNumThreads(before);
  EXPECT_EQ(one.losses, two.losses);
  ExpectSameCheckpoint(one.last_checkpoint, two.last_checkpoint);
}

TEST_F(TrainLoop, LossAndValidationEpeFall) {
  // Fixed seed; the full figures (configs/small.yaml, 150 iterations) are in the README.
  TrainConfig config = Tiny("lac_gwcnet", 14);
  config.val_interval = 14;
  Communicator single;
  TrainOptions options = Quiet("run");
  const TrainResult r = RunTraining(config, options, &single);
  ASSERT_EQ(r.losses.size(), 14u);
  const double first = (r.losses[0] + r.losses[1] + r.losses[2]) / 3.0;
  const double last = (r.losses[11] + r.losses[12] + r.losses[13]) / 3.0;
  std::printf("loss %.3f -> %.3f, val EPE %.3f -> %.3f\n", first, last, r.validations.front().epe, r.validations.back().epe);
  EXPECT_LT(last, 0.7 * first);
  ASSERT_EQ(r.validations.size(), 2u);  // before training and at the end
  EXPECT_EQ(r.validations.front().iteration, 0);
  EXPECT_LT(r.validations.back().epe, 0.8 * r.validations.front().epe);
}

TEST_F(TrainLoop, ExportedWeightsLoadIntoTheStage) {
  TrainConfig config = Tiny("lac_gwcnet(refine=dsr,lsp=ss)", 1);
  Communicator single;
  TrainOptions options = Quiet("run");
  const TrainResult r = RunTraining(config, options, &single);
  const std::string weights = Out("w.safetensors");
  EXPECT_GT(ExportCheckpointWeights(r.last_checkpoint, weights), 100u);
  LacGwcNetStageOptions stage_options;
  stage_options.refine = models::RefineMode::kDsr;
  stage_options.lsp = models::LspMode::kSingle;
  stage_options.max_disparity = 16;
  Rng rng(99);
  models::LacGwcNet net(stage_options.ToModelOptions(), &rng);
  LoadLacWeights(weights, &net);
  const SafetensorsContent ckpt = ReadSafetensors(r.last_checkpoint);
  int compared = 0;
  for (const auto& [key, t] : net.StateDict()) {
    const Tensor& saved = ckpt.tensors.at("model." + key);
    ASSERT_EQ(std::memcmp(t.raw(), saved.raw(), t.nbytes()), 0) << key;
    ++compared;
  }
  EXPECT_GT(compared, 100);
  // Another model's weights do not load (the stage names the missing keys).
  stage_options.lsp = models::LspMode::kFull;
  models::LacGwcNet full(stage_options.ToModelOptions(), &rng);
  EXPECT_THROW(LoadLacWeights(weights, &full), InvalidArgument);
  EXPECT_THROW(ExportCheckpointWeights(weights, Out("again.safetensors")), FormatError);  // not a checkpoint
  EXPECT_FALSE(fs::exists(Out("again.safetensors")));
}

// configs/tiny_lac_ganet.yaml: LaC + GA-Net-deep (and GA-Net-deep alone) overfit its one
// synthetic pair in 12 iterations (fixed seed): the validation EPE on that pair halves, and the
// mean of the last three losses falls below 0.6x (LaC, whose loss is mostly a cross-entropy with
// the target's entropy, about 3.9 here, as its floor) or 0.25x (GA-Net's smooth-L1) the first three's.
TEST_F(TrainLoop, GanetModelsOverfitTheTinyConfigsPair) {
  for (const auto& [model, factor] : {std::pair<const char*, double>{"lac_ganet", 0.6}, {"ganet_deep", 0.25}}) {
    SCOPED_TRACE(model);
    TrainConfig config = LoadTrainConfig(std::string(STEREO_CONFIGS_DIR) + "/tiny_lac_ganet.yaml");
    config.model = model;
    config.iterations = 12;
    config.val_interval = 12;
    Communicator single;
    TrainOptions options;
    options.out_dir = Out(model);
    options.progress = false;
    const TrainResult r = RunTraining(config, options, &single);
    ASSERT_EQ(r.losses.size(), 12u);
    const double first = (r.losses[0] + r.losses[1] + r.losses[2]) / 3.0;
    const double last = (r.losses[9] + r.losses[10] + r.losses[11]) / 3.0;
    std::printf("%s: loss %.3f -> %.3f, val EPE %.3f -> %.3f\n", model, first, last, r.validations.front().epe,
                r.validations.back().epe);
    EXPECT_LT(last, factor * first);
    EXPECT_LT(r.validations.back().epe, 0.5 * r.validations.front().epe);
  }
  // GA-Net needs crops that are multiples of 48; the message says so.
  TrainConfig config = Tiny("lac_ganet", 1);
  config.max_disp = 12;
  Communicator single;
  TrainOptions options;
  options.out_dir = Out("bad");
  try {
    RunTraining(config, options, &single);
    ADD_FAILURE() << "trained on 64x32 crops";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("multiples of 48"), std::string::npos) << e.what();
  }
}

TEST_F(TrainLoop, BadModelSpecsAreNamed) {
  Communicator single;
  TrainOptions options;
  options.out_dir = Out("run");
  auto error = [&](const std::string& model) {
    try {
      RunTraining(Tiny(model, 1), options, &single);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("census").find("stage 'census' cannot be trained (trainable: csr, dsr, ganet_deep, lac_ganet, lac_gwcnet, learned_cost)"), std::string::npos) << error("census");
  EXPECT_NE(error("dsr").find("refines the output of classical stages"), std::string::npos) << error("dsr");
  EXPECT_NE(error("census > sgm > wta > lac_gwcnet").find("one learned stage"), std::string::npos);
  EXPECT_NE(error("lac_gwcnet(refine=fancy)").find("refine"), std::string::npos);
  EXPECT_NE(error("lac_gwcnet(maxdisp=32)").find("contradicts"), std::string::npos);
  EXPECT_NE(error("lac_gwcnet > wta").find("one learned stage"), std::string::npos);
  EXPECT_FALSE(fs::exists(Out("run") + "/log.csv")) << "nothing is written for a bad config";
}

}  // namespace
}  // namespace stereo::nn::train
