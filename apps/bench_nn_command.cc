// `stereo bench-nn`: the CNN engine's op benchmark (stereo::nn_bench), its flags read by the
// shared FlagParser like every other command (unknown or repeated flags are refused). `--model`
// hands over to bench_model_command.cc.
#include <string>

#include "commands.h"
#include "flags.h"
#include "stereo/base/error.h"
#include "stereo/nn/bench.h"

namespace stereo::cli {

int RunBenchNn(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--model") return RunBenchModel(argc, argv);
  }
  nn::kernels::BenchNnOptions options;
  FlagParser flags("bench-nn", "[--json] [--quick] [--memory] [--runs N] [--threads N] [--only OP]",
                   nn::kernels::BenchNnDescription());
  flags.Bool("--json", &options.json, "print a JSON report instead of a table");
  flags.Bool("--quick", &options.quick, "smaller shapes (/ 4 per spatial dim), for a smoke run of a few seconds");
  flags.Bool("--memory", &options.memory, "also run the NoGrad memory probe");
  flags.Int("", "--runs", &options.runs, "timed runs per pass (median reported), 1..1000");
  flags.Int("", "--threads", &options.threads, "worker threads, 1..1000 (as the FMA peak loop)");
  flags.String("", "--only", &options.only, "OP", "run only the op of that name, or 'memory' for the probe alone");
  if (!flags.Parse(argc, argv)) return 0;
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(error);
  try {
    nn::kernels::RunBenchNn(options);
  } catch (const InvalidArgument& e) {
    throw UsageError(e.what());  // an --only that names no op is a command-line mistake
  }
  return 0;
}

}  // namespace stereo::cli
