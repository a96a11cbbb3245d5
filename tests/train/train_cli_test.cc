// `stereo train` / `stereo export` through the binary: exit codes, messages, no output for a bad
// config, and MPI data parallelism: `mpirun -np 2` with accumulation 1 gives bit-for-bit the
// weights (and Adam state) of one process with accumulation 2, also across a resume.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "stereo/nn/safetensors.h"

namespace {

namespace fs = std::filesystem;
using stereo::nn::ReadSafetensors;

struct ShellResult {
  int status = -1;
  std::string output;
};

ShellResult Shell(const std::string& command) {
  ShellResult r;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) r.output.append(buffer, n);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

class TrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("stereo_train_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name)) << text;
    return Path(name);
  }
  static std::string Config(int accumulation, int iterations) {
    return "model: \"lac_gwcnet(refine=csr)\"\nmax_disp: 16\nseed: 2\niterations: " + std::to_string(iterations) +
           "\nbatch_size: 1\naccumulation: " + std::to_string(accumulation) +
           "\ncrop: [64, 32]\naugment: {color_jitter: 0.1}\n"
           "train_data:\n  - synthetic: {count: 5, width: 80, height: 40, max_disparity: 12, seed: 3}\n";
  }
  fs::path dir_;
};

void ExpectSameTensors(const std::string& a, const std::string& b) {
  const auto x = ReadSafetensors(a), y = ReadSafetensors(b);
  ASSERT_EQ(x.tensors.size(), y.tensors.size());
  for (const auto& [key, t] : x.tensors) {
    const auto& u = y.tensors.at(key);
    ASSERT_EQ(t.shape(), u.shape()) << key;
    ASSERT_EQ(std::memcmp(t.raw(), u.raw(), t.nbytes()), 0) << key << " differs between " << a << " and " << b;
  }
}

TEST_F(TrainCli, UsageAndConfigErrors) {
  const std::string cli = STEREO_CLI_PATH;
  EXPECT_EQ(Shell(cli + " train").status, 2);
  const std::string bad = Write("bad.yaml", Config(1, 1) + "learning_rate: 0.1\n");
  const ShellResult r = Shell(cli + " train --config " + bad + " --out " + Path("out"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("bad.yaml':11:1: unknown key 'learning_rate'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(Path("out")));
  EXPECT_EQ(Shell(cli + " export " + Path("none.safetensors") + " -o " + Path("w.safetensors")).status, 1);
  EXPECT_FALSE(fs::exists(Path("w.safetensors")));
}

TEST_F(TrainCli, TrainAndExport) {
  const std::string cli = STEREO_CLI_PATH;
  const std::string cfg = Write("c.yaml", Config(1, 2));
  const ShellResult r = Shell(cli + " train --config " + cfg + " --out " + Path("out") + " --threads 2");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("2/2 loss"), std::string::npos) << r.output;  // the progress line
  for (const char* f : {"log.csv", "curves.png", "checkpoint_final.safetensors"}) EXPECT_TRUE(fs::exists(Path("out") + "/" + f)) << f;
  const ShellResult e = Shell(cli + " export " + Path("out/checkpoint_final.safetensors") + " -o " + Path("w.safetensors"));
  ASSERT_EQ(e.status, 0) << e.output;
  const auto w = ReadSafetensors(Path("w.safetensors"));
  EXPECT_TRUE(w.tensors.count("refine_module.p_conv.weight") || w.tensors.size() > 100);
  for (const auto& [key, t] : w.tensors) EXPECT_NE(key.rfind("optimizer.", 0), 0u) << key;
}

TEST_F(TrainCli, CtrlCEndsTheRunWithACheckpointAndExitCode130) {
  const std::string cli = STEREO_CLI_PATH;
  // Far more iterations than can finish before the signal; SIGINT after 3 s (the handler is
  // installed before the data and the model are prepared, so an early signal works too).
  const std::string config = Write("long.yaml", Config(1, 100000));
  const ShellResult r =
      Shell("timeout --preserve-status -s INT 3 " + cli + " train --quiet --config " + config + " --out " + Path("out"));
  ASSERT_EQ(r.status, 130) << r.output;
  const size_t at = r.output.find("interrupted after iteration ");
  ASSERT_NE(at, std::string::npos) << r.output;
  const int iteration = std::atoi(r.output.c_str() + at + std::strlen("interrupted after iteration "));
  ASSERT_GE(iteration, 1) << r.output;
  const std::string checkpoint = Path("out") + "/checkpoint_" + std::to_string(iteration) + ".safetensors";
  ASSERT_TRUE(fs::exists(checkpoint)) << r.output;
  EXPECT_NE(r.output.find("--resume " + checkpoint), std::string::npos) << r.output;
  const ShellResult resumed = Shell(cli + " train --quiet --config " + config + " --out " + Path("out") + " --resume " +
                                    checkpoint + " --stop-after " + std::to_string(iteration + 1));
  EXPECT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_TRUE(fs::exists(Path("out") + "/checkpoint_" + std::to_string(iteration + 1) + ".safetensors")) << resumed.output;
}

TEST_F(TrainCli, MpiTwoRanksEqualOneProcessWithAccumulation) {
#if !STEREO_TRAIN_HAVE_MPI
  GTEST_SKIP() << "built without MPI (install libopenmpi-dev and re-run cmake)";
#else
  const std::string cli = STEREO_CLI_PATH;
  std::string mpirun = STEREO_MPIEXEC;
  if (mpirun.empty()) mpirun = "mpirun";
  const std::string launch = mpirun + " --allow-run-as-root --oversubscribe -np 2 ";
  const std::string one = Write("one.yaml", Config(2, 3));
  const std::string two = Write("two.yaml", Config(1, 3));
  ShellResult r = Shell(cli + " train --quiet --threads 1 --config " + one + " --out " + Path("single"));
  ASSERT_EQ(r.status, 0) << r.output;
  r = Shell(launch + cli + " train --quiet --threads 1 --config " + two + " --out " + Path("mpi"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("(2 processes)"), std::string::npos) << r.output;
  ExpectSameTensors(Path("single/checkpoint_final.safetensors"), Path("mpi/checkpoint_final.safetensors"));
  // Interrupted after iteration 1 and resumed on both ranks: still the same bits.
  r = Shell(launch + cli + " train --quiet --threads 1 --stop-after 1 --config " + two + " --out " + Path("mpi2"));
  ASSERT_EQ(r.status, 0) << r.output;
  r = Shell(launch + cli + " train --quiet --threads 1 --config " + two + " --out " + Path("mpi2") + " --resume " +
            Path("mpi2/checkpoint_1.safetensors"));
  ASSERT_EQ(r.status, 0) << r.output;
  ExpectSameTensors(Path("single/checkpoint_final.safetensors"), Path("mpi2/checkpoint_final.safetensors"));
#endif
}

}  // namespace
