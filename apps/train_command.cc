// stereo train --config CFG.yaml [--resume CKPT] [--out DIR], and stereo export CKPT -o W.safetensors.
#include <atomic>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <string>

#include <time.h>
#include <unistd.h>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/train/config.h"
#include "stereo/nn/train/distributed.h"
#include "stereo/nn/train/trainer.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {
namespace {
std::atomic<bool> g_interrupted{false};
std::atomic<int64_t> g_first_interrupt_ns{0};
static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int64_t>::is_always_lock_free,
              "the SIGINT handler needs lock-free atomics");

int64_t MonotonicNs() {  // clock_gettime is async-signal-safe
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

// First Ctrl-C (or SIGTERM, as a batch scheduler sends before killing a job): finish the current
// iteration, write a checkpoint, exit 130. Another one at least a second later ends the process at
// once; copies within that second are the same request arriving twice (a terminal signals the
// whole process group, and launchers such as mpirun or timeout forward it to their children too).
extern "C" void OnInterrupt(int signal_number) {
  const int64_t now = MonotonicNs();
  if (g_interrupted.exchange(true)) {
    if (now - g_first_interrupt_ns.load() < 1000000000) return;
    std::signal(signal_number, SIG_DFL);
    std::raise(signal_number);
    return;
  }
  g_first_interrupt_ns.store(now);
  const char message[] = "\ninterrupted: finishing this iteration and writing a checkpoint (again to abort)\n";
  ssize_t ignored = write(2, message, sizeof(message) - 1);
  (void)ignored;
}

// Installs OnInterrupt for SIGINT and SIGTERM while alive, restoring the previous handlers.
class InterruptScope {
 public:
  InterruptScope() {
    struct sigaction action {};
    action.sa_handler = OnInterrupt;
    sigemptyset(&action.sa_mask);  // the handlers never nest: each blocks both signals
    sigaddset(&action.sa_mask, SIGINT);
    sigaddset(&action.sa_mask, SIGTERM);
    sigaction(SIGINT, &action, &previous_int_);
    sigaction(SIGTERM, &action, &previous_term_);
  }
  ~InterruptScope() {
    sigaction(SIGINT, &previous_int_, nullptr);
    sigaction(SIGTERM, &previous_term_, nullptr);
  }
  InterruptScope(const InterruptScope&) = delete;
  InterruptScope& operator=(const InterruptScope&) = delete;

 private:
  struct sigaction previous_int_ {}, previous_term_ {};
};
}  // namespace

int RunTrain(int argc, char** argv) {
  std::string config_path, resume, out = "train_out";
  int threads = -1;
  bool quiet = false;
  int stop_after = 0;
  FlagParser flags("train", "--config CFG.yaml [flags]",
                   "Trains a learned stage (e.g. lac_gwcnet(refine=dsr)) from a YAML / JSON config (see\n"
                   "configs/ and nets/train/include/stereo/nn/train/config.h). Writes checkpoints, log.csv and\n"
                   "curves.png to --out. Under mpirun / srun every rank takes its shard of each batch and the\n"
                   "gradients are summed in a fixed order: results do not depend on timing.\n"
                   "Ctrl-C (SIGINT) or SIGTERM ends the run after the current iteration with a checkpoint to\n"
                   "--resume from (exit code 130); a second one aborts at once.");
  flags.String("-c", "--config", &config_path, "CFG", "training config (.yaml, .yml or .json), required");
  flags.String("", "--resume", &resume, "CKPT", "continue bit-identically from a checkpoint of this config");
  flags.String("-o", "--out", &out, "DIR", "output folder (created if missing)");
  flags.Int("", "--threads", &threads, "worker threads per process, -1 = all cores (results do not depend on it)");
  flags.Int("", "--stop-after", &stop_after, "stop after this iteration with a checkpoint (0 = run to the end)");
  flags.Bool("--quiet", &quiet, "no progress bar");
  if (!flags.Parse(argc, argv)) return 0;
  if (config_path.empty()) throw UsageError("--config CFG.yaml is required");
  if (threads == 0 || threads < -1) throw UsageError("--threads: expected -1 or a positive count, got " + std::to_string(threads));
  if (stop_after < 0) throw UsageError("--stop-after: expected >= 0, got " + std::to_string(stop_after));
  RegisterBuiltinStages();
  const nn::train::TrainConfig config = nn::train::LoadTrainConfig(config_path);
  if (threads > 0) SetNumThreads(threads);
  std::unique_ptr<nn::train::Communicator> comm = nn::train::MakeCommunicator();
  nn::train::TrainOptions options;
  options.out_dir = out;
  options.resume = resume;
  options.progress = !quiet;
  options.stop_after = stop_after;
  options.interrupt = &g_interrupted;
  InterruptScope interrupt_scope;
  const nn::train::TrainResult result = nn::train::RunTraining(config, options, comm.get());
  if (comm->rank() == 0) {
    std::printf("trained iterations %lld..%lld in %.1f s (%d process%s); checkpoint %s\n",
                static_cast<long long>(result.first_iteration + 1), static_cast<long long>(result.last_iteration),
                result.seconds, comm->size(), comm->size() == 1 ? "" : "es", result.last_checkpoint.c_str());
    if (!result.losses.empty()) {
      std::printf("loss %.6g -> %.6g, training EPE %.4g -> %.4g\n", result.losses.front(), result.losses.back(),
                  result.epes.front(), result.epes.back());
    }
    for (const auto& v : result.validations) {
      std::printf("validation @%lld: EPE %.4g, bad-1 %.2f %%, bad-3 %.2f %%, D1 %.2f %% (%lld px)\n",
                  static_cast<long long>(v.iteration), v.epe, v.bad1, v.bad3, v.d1, static_cast<long long>(v.pixels));
    }
    if (result.interrupted) {
      std::printf("interrupted after iteration %lld: continue with --resume %s\n",
                  static_cast<long long>(result.last_iteration), result.last_checkpoint.c_str());
    }
  }
  return result.interrupted ? 130 : 0;
}

int RunExport(int argc, char** argv) {
  std::string checkpoint, output;
  FlagParser flags("export", "CKPT -o W.safetensors",
                   "Writes the model weights of a training checkpoint with the official key names, for\n"
                   "`stereo match -p lac_gwcnet --weights W.safetensors` (written atomically).");
  flags.Positional("CKPT", &checkpoint, "checkpoint written by stereo train");
  flags.String("-o", "--output", &output, "W.safetensors", "weights file to write, required");
  if (!flags.Parse(argc, argv)) return 0;
  if (output.empty()) throw UsageError("-o W.safetensors is required");
  CheckOutputPath(output, {".safetensors"}, "-o");
  const size_t n = nn::train::ExportCheckpointWeights(checkpoint, output);
  std::printf("wrote %zu tensors to %s\n", n, output.c_str());
  return 0;
}

}  // namespace stereo::cli
