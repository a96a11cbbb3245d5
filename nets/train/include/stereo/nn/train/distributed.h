// Data-parallel communication for the trainer: one process (the default) or MPI ranks.
//
// Only the collectives the trainer needs, all deterministic: AllGather returns every rank's
// buffer in rank order, so each rank can sum the gradients in one fixed order (results never
// depend on message timing), and Broadcast copies rank 0's bytes (BN buffers) to every rank.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

namespace stereo::nn::train {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const { return 0; }
  virtual int size() const { return 1; }
  // `all` = the concatenation of every rank's `local` (same length everywhere), rank order.
  virtual void AllGather(const std::vector<float>& local, std::vector<float>* all) { *all = local; }
  virtual void AllGather(const std::vector<double>& local, std::vector<double>* all) { *all = local; }
  // Rank 0's `bytes` bytes at `data` to every rank.
  virtual void Broadcast(void* /*data*/, size_t /*bytes*/) {}
  virtual void Barrier() {}
};

// True when this binary was built with MPI (CMake found it).
bool MpiAvailable();
// True when the process runs under an MPI launcher (mpirun / mpiexec / srun with PMI / PMIx).
bool LaunchedUnderMpi();
// MPI when LaunchedUnderMpi() (initialising it; finalised when the object dies), else the
// single-process communicator. Throws stereo::Error when launched under MPI but built without it.
std::unique_ptr<Communicator> MakeCommunicator();

}  // namespace stereo::nn::train
