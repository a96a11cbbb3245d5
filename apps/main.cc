// stereo: the command-line harness. One subcommand per file; see `stereo --help`.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "commands.h"
#include "flags.h"
#include "stereo/base/error.h"

namespace {

constexpr const char* kUsage =
    "usage: stereo COMMAND [args] [flags]   (stereo COMMAND --help for details)\n"
    "\n"
    "commands:\n"
    "  match     LEFT RIGHT: compute a disparity map with a pipeline\n"
    "  eval      --data DIR: run pipelines on datasets and tabulate metrics\n"
    "  stages    list every stage with its options\n"
    "  presets   list the named pipelines\n"
    "  viz       DISP: colour map (and error map against ground truth)\n"
    "  bench     LEFT RIGHT: time a pipeline against OpenCV's StereoSGBM\n"
    "  bench-nn  time the CNN kernels (--model SPEC: a whole network, see bench-nn --model --help)\n"
    "  complexity parameters, MACs per part and peak memory of a network (-p SPEC --size WxH)\n"
    "  ablate    CONFIG.yaml: ablation grid (variants x perturbations x scenes) -> paper-style tables\n"
    "  train     --config CFG.yaml: train a learned stage (MPI data-parallel under mpirun)\n"
    "  export    CKPT -o W.safetensors: the weights of a training checkpoint\n"
    "  help      COMMAND: the flags of one command (= stereo COMMAND --help)\n"
    "\n"
    "stereo --version prints the version.\n"
    "\n"
    "exit status: 0 success, 1 error (bad input file, option or spec), 2 command-line mistake\n";

int Dispatch(const std::string& command, int argc, char** argv) {
  using namespace stereo::cli;
  if (command == "match") return RunMatch(argc, argv);
  if (command == "eval") return RunEval(argc, argv);
  if (command == "stages") return RunStages(argc, argv);
  if (command == "presets") return RunPresets(argc, argv);
  if (command == "viz") return RunViz(argc, argv);
  if (command == "bench") return RunBench(argc, argv);
  if (command == "complexity") return RunComplexity(argc, argv);
  if (command == "ablate") return RunAblate(argc, argv);
  if (command == "train" || command == "export") {
#ifdef STEREO_HAVE_NN_TRAIN
    return command == "train" ? RunTrain(argc, argv) : RunExport(argc, argv);
#else
    throw stereo::Error(command + " is not available: this build has no stereo::nn_train target");
#endif
  }
  if (command == "bench-nn") {
#ifdef STEREO_HAVE_NN_KERNELS
    return RunBenchNn(argc, argv);
#else
    for (int i = 1; i < argc; ++i) {
      if (std::string(argv[i]) == "--model") return RunBenchModel(argc, argv);
    }
    throw stereo::Error("bench-nn is not available: this build has no stereo::nn_kernels target");
#endif
  }
  throw UsageError("unknown command '" + command + "'; commands: match eval stages presets viz bench bench-nn complexity ablate train export");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  const std::string command = argv[1];
  if (command == "--version" || command == "version") {
    std::printf("stereo %s\n", STEREO_VERSION);
    return 0;
  }
  if (command == "--help" || command == "-h" || command == "help") {
    if (argc < 3) {
      std::fputs(kUsage, stdout);
      return 0;
    }
  }
  try {
    if (command == "help" || command == "--help" || command == "-h") {
      // `stereo help match` = `stereo match --help`.
      char help_flag[] = "--help";
      char* help_argv[] = {argv[2], help_flag, nullptr};
      return Dispatch(argv[2], 2, help_argv);
    }
    return Dispatch(command, argc - 1, argv + 1);
  } catch (const stereo::cli::UsageError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const stereo::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    // OpenCV or the standard library: still a clean message and a non-zero status, never a crash.
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
