// The training loop behind `stereo train`.
//
// One optimiser step t (0-based) with P processes, batch size B and accumulation A:
//   1. M = A * P micro-batches of B samples: micro-batch m holds stream samples
//      t * B * M + m * B ..., and process r computes m in [r * A, (r + 1) * A) (data.h).
//   2. Each micro-batch: zero gradients, training forward, loss, backward; its gradient is kept.
//   3. The gradients of all M micro-batches are gathered (MPI_Allgather) and summed in the order
//      m = 0, 1, ..., M - 1, then divided by M: every process holds the same bits, whatever P.
//   4. Adam step at the schedule's lr for epoch floor(t * B * M / N) (N = training pairs).
//   5. BN running statistics follow micro-batch 0 alone (as nn.DataParallel keeps replica 0's);
//      rank 0 broadcasts them.
// So `mpirun -np P` with accumulation A computes bit-for-bit what one process computes with
// accumulation A * P. (One process with batch size B * P is not the same computation: batch
// norm then normalises over B * P samples instead of B.)
//
// Outputs in out_dir (rank 0 only, all atomic): checkpoint_<iteration>.safetensors every
// checkpoint_interval iterations and checkpoint_final.safetensors (model, Adam state, and
// metadata: iteration, seed, model spec, data order check), log.csv (one row per log_interval
// iterations and per validation), curves.png (training loss / EPE and validation EPE).
// Resuming restores the checkpoint and continues with step `iteration`: since every random
// choice is a function of (seed, sample number), the continuation is bit-identical to an
// uninterrupted run.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "stereo/nn/train/config.h"
#include "stereo/nn/train/distributed.h"

namespace stereo::nn::train {

struct TrainOptions {
  std::string out_dir = "train_out";  // created if missing
  std::string resume;                 // checkpoint to continue from, or empty
  bool progress = true;               // progress bar on stderr (rank 0)
  int64_t stop_after = 0;             // > 0: stop (with a checkpoint) after this iteration, as if interrupted
  // When set and true at the end of an iteration on any rank (e.g. set by a SIGINT handler),
  // every rank stops after that iteration and rank 0 writes a checkpoint to resume from; the
  // ranks agree through the communicator, so none is left waiting in a collective.
  const std::atomic<bool>* interrupt = nullptr;
};

struct ValidationMetrics {
  int64_t iteration = 0;
  double epe = 0, bad1 = 0, bad3 = 0, d1 = 0;  // pixels; percent of valid GT pixels
  int64_t pixels = 0;
};

struct TrainResult {
  int64_t first_iteration = 0, last_iteration = 0;  // iterations run in this call: (first, last]
  std::vector<double> losses;                       // mean loss of every step run in this call
  std::vector<double> epes;                         // training EPE of every step
  std::vector<ValidationMetrics> validations;
  std::string last_checkpoint;
  bool interrupted = false;  // stopped early through TrainOptions::interrupt
  double seconds = 0;
};

// Throws stereo::Error subclasses for bad configs, data and checkpoints (nothing is written
// before the config, the model and the data resolved).
TrainResult RunTraining(const TrainConfig& config, const TrainOptions& options, Communicator* comm);

// `stereo export`: the model weights of a checkpoint (official key names, loadable with
// lac_gwcnet(weights=...)), written atomically. Returns the number of tensors.
size_t ExportCheckpointWeights(const std::string& checkpoint, const std::string& output);

// Writes the training / validation curves of a log.csv as a PNG (atomic).
void WriteCurvesPng(const std::string& csv_path, const std::string& png_path);

}  // namespace stereo::nn::train
