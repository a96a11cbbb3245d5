#include "stereo/nn/train/distributed.h"

#include <cstdlib>

#include "stereo/base/error.h"

#ifdef STEREO_HAVE_MPI
#include <mpi.h>
#endif

namespace stereo::nn::train {
namespace {

#ifdef STEREO_HAVE_MPI
void Check(int code, const char* what) {
  if (code != MPI_SUCCESS) throw Error(std::string("MPI: ") + what + " failed (code " + std::to_string(code) + ")");
}

class MpiCommunicator : public Communicator {
 public:
  MpiCommunicator() {
    int initialised = 0;
    MPI_Initialized(&initialised);
    if (!initialised) {
      Check(MPI_Init(nullptr, nullptr), "MPI_Init");
      owns_ = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiCommunicator() override {
    if (owns_) MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void AllGather(const std::vector<float>& local, std::vector<float>* all) override {
    all->resize(local.size() * size_);
    Check(MPI_Allgather(local.data(), static_cast<int>(local.size()), MPI_FLOAT, all->data(),
                        static_cast<int>(local.size()), MPI_FLOAT, MPI_COMM_WORLD), "MPI_Allgather");
  }
  void AllGather(const std::vector<double>& local, std::vector<double>* all) override {
    all->resize(local.size() * size_);
    Check(MPI_Allgather(local.data(), static_cast<int>(local.size()), MPI_DOUBLE, all->data(),
                        static_cast<int>(local.size()), MPI_DOUBLE, MPI_COMM_WORLD), "MPI_Allgather");
  }
  void Broadcast(void* data, size_t bytes) override {
    Check(MPI_Bcast(data, static_cast<int>(bytes), MPI_BYTE, 0, MPI_COMM_WORLD), "MPI_Bcast");
  }
  void Barrier() override { Check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier"); }

 private:
  int rank_ = 0, size_ = 1;
  bool owns_ = false;
};
#endif

}  // namespace

bool MpiAvailable() {
#ifdef STEREO_HAVE_MPI
  return true;
#else
  return false;
#endif
}

bool LaunchedUnderMpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK", "MPI_LOCALNRANKS"}) {
    if (std::getenv(v) != nullptr) return true;
  }
  return false;
}

std::unique_ptr<Communicator> MakeCommunicator() {
  if (!LaunchedUnderMpi()) return std::make_unique<Communicator>();
#ifdef STEREO_HAVE_MPI
  return std::make_unique<MpiCommunicator>();
#else
  throw Error("this process was started by an MPI launcher, but stereo was built without MPI "
              "(install libopenmpi-dev and re-run cmake; see README 'Training')");
#endif
}

}  // namespace stereo::nn::train
