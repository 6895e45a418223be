#pragma once

// The processes of one data-parallel `silk train` (docs/training.md, "Several devices"):
// the ranks of MPI_COMM_WORLD when silk was built with Open MPI (SILK_HAVE_MPI) and started by an
// MPI launcher (mpirun, mpiexec, srun), else a group of one process that never touches MPI.

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace silk {

// Thrown on the ranks that did not fail when another rank failed during set-up: that rank has
// printed the error; these exit non-zero without a second message.
struct OtherRankFailed : std::runtime_error {
  OtherRankFailed() : std::runtime_error("another rank failed") {}
};

class ProcessGroup {
 public:
  // The world: MPI is initialised on the first call when the process was started by an MPI
  // launcher (and finalised at exit). Not thread-safe.
  static ProcessGroup& World();

  // The rank an MPI launcher gave this process, from its environment, without MPI (0: none).
  static int LaunchedRank();

  int rank() const { return rank_; }
  int size() const { return size_; }
  // Rank and size among the processes on this host (which device a rank drives).
  int local_rank() const { return local_rank_; }
  int local_size() const { return local_size_; }
  bool distributed() const { return size_ > 1; }

  // Element-wise sums over the ranks, in place (MPI_Allreduce); every rank gets the same bits,
  // but the order of the additions is MPI's (the gradients use Gather and lib/train/shards.h).
  void Sum(float* data, size_t count) const;
  void Sum(double* data, size_t count) const;
  // Rank 0 gets every rank's floats, in rank order: rank r sends counts[r] floats from `mine`,
  // rank 0 receives them all into `all` (the sum of counts; ignored on other ranks). MPI_Gatherv.
  void Gather(const float* mine, const std::vector<size_t>& counts, float* all) const;
  // Rank 0's values on every rank (MPI_Bcast).
  void Broadcast(double* data, size_t count) const;
  void Broadcast(float* data, size_t count) const;
  // Returns when every rank has called it (MPI_Barrier).
  void Barrier() const;
  // The smallest and largest of `value` over the ranks.
  void MinMax(uint64_t value, uint64_t* min, uint64_t* max) const;

  // A set-up step every rank calls with "" (it went well) or its error message. If some rank
  // failed, the lowest failing rank throws silk::Error(its message, with "rank R: " when R > 0)
  // and the others throw OtherRankFailed, so the job prints one error line and every rank exits
  // non-zero. A group of one throws nothing (its errors were thrown where they happened).
  void Agree(const std::string& failure) const;

  // After set-up: an error on one rank ends every rank of the job (MPI_Abort) after printing
  // "silk train: error: rank R: MESSAGE". Never returns when distributed; a group of one
  // returns (the caller rethrows).
  void AbortJob(const std::string& message) const;

 private:
  ProcessGroup() = default;
  int rank_ = 0, size_ = 1, local_rank_ = 0, local_size_ = 1;
};

}  // namespace silk
