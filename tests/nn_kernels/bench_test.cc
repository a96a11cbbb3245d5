// bench-nn smoke test: option checks and the JSON report of a quick run. The command line
// (`stereo bench-nn`, the CLI's flag parser) is tested in tests/apps/cli_fixes_test.cc.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/nn/bench.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

BenchNnOptions Quick(int threads) {
  BenchNnOptions options;
  options.quick = options.json = true;
  options.runs = 1;
  options.threads = threads;
  return options;
}

TEST(BenchNn, RejectsBadCountsAndUnknownOps) {
  std::string error;
  EXPECT_TRUE(BenchNnOptions{}.IsValid(&error));
  BenchNnOptions bad;
  bad.runs = 0;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("runs"), std::string::npos) << error;
  bad = {};
  bad.threads = 1001;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("threads"), std::string::npos) << error;
  EXPECT_THROW(RunBenchNn(bad), InvalidArgument);
  BenchNnOptions unknown = Quick(1);
  unknown.only = "no_such_op";
  ::testing::internal::CaptureStdout();
  EXPECT_THROW(RunBenchNn(unknown), InvalidArgument);
  ::testing::internal::GetCapturedStdout();
}

TEST(BenchNn, QuickJsonListsEveryOpWithPositiveFigures) {
  ::testing::internal::CaptureStdout();
  RunBenchNn(Quick(1));
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("\"peak_gflops\": "), std::string::npos) << out;
  // Every convolution is listed with a positive forward rate (other ops report gflops 0).
  for (const char* name : {"conv3d_3x3x3_64to32", "conv3d_3x3x3_32to32", "conv3d_3x3x3_32to64_s2",
                           "convtranspose3d_3x3x3_64to32_s2", "conv2d_3x3_32to32"}) {
    const size_t entry = out.find(std::string("\"name\": \"") + name + "\"");
    ASSERT_NE(entry, std::string::npos) << name;
    const size_t gflops = out.find("\"gflops\": ", entry);
    ASSERT_NE(gflops, std::string::npos) << name;
    EXPECT_GT(std::stod(out.substr(gflops + 10)), 0.0) << name;
  }
  // The peak is measured, so it must be a positive number on any x86-64 with AVX2.
  const size_t at = out.find("\"peak_gflops\": ") + 15;
  EXPECT_GT(std::stod(out.substr(at)), 0.0);
}

// The memory probe's workspace figure is the kernels' own for the chain's largest conv (64 -> 32
// channels on the quick 12x16x32 volume), not an estimate.
TEST(BenchNn, MemoryProbeReportsTheLargestConvsWorkspace) {
  BenchNnOptions options = Quick(1);
  options.only = "memory";
  options.runs = 3;
  ::testing::internal::CaptureStdout();
  RunBenchNn(options);
  const std::string out = ::testing::internal::GetCapturedStdout();
  const size_t at = out.find("\"workspace_mib\": ");
  ASSERT_NE(at, std::string::npos) << out;
  Conv3dShape conv;
  conv.c = 64, conv.k = 32, conv.d = 12, conv.h = 16, conv.w = 32;
  conv.t = conv.r = conv.s = 3;
  conv.pad_d = conv.pad_h = conv.pad_w = 1;
  const double expected = double(Conv3dWorkspaceBytes(conv, 1)) / (1024.0 * 1024.0);
  EXPECT_GT(expected, 0.1);
  EXPECT_NEAR(std::stod(out.substr(at + 17)), expected, 0.051) << out;  // printed with one decimal
}

}  // namespace
}  // namespace stereo::nn::kernels
