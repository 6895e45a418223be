#include "lib/train/distributed.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "lib/util/error.h"

#ifdef SILK_HAVE_MPI
#define OMPI_SKIP_MPICXX 1  // the C API only
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace silk {

namespace {

// The number of processes a launcher says it started (0: none said).
long LaunchedProcessCount() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE", "SLURM_STEP_NUM_TASKS"})
    if (const char* value = std::getenv(name)) return std::atol(value);
  return 0;
}

bool StartedByMpiLauncher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(name)) return true;
  return false;
}

#ifdef SILK_HAVE_MPI
void FinalizeMpi() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}
#endif

}  // namespace

int ProcessGroup::LaunchedRank() {
  for (const char* name : {"OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"})
    if (const char* value = std::getenv(name)) return std::atoi(value);
  return 0;
}

ProcessGroup& ProcessGroup::World() {
  static ProcessGroup* world = [] {
    auto* group = new ProcessGroup();
    const long launched = LaunchedProcessCount();
#ifdef SILK_HAVE_MPI
    if (StartedByMpiLauncher()) {
      MPI_Init(nullptr, nullptr);
      std::atexit(FinalizeMpi);
      MPI_Comm_rank(MPI_COMM_WORLD, &group->rank_);
      MPI_Comm_size(MPI_COMM_WORLD, &group->size_);
      MPI_Comm local;
      MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, group->rank_, MPI_INFO_NULL,
                          &local);
      MPI_Comm_rank(local, &group->local_rank_);
      MPI_Comm_size(local, &group->local_size_);
      MPI_Comm_free(&local);
    }
    if (launched > 1 && group->size_ != launched)
      throw Error("started as one of " + std::to_string(launched) + " processes, but MPI sees " +
                  std::to_string(group->size_) + " (under Slurm use srun --mpi=pmix, or mpirun)");
#else
    if (launched > 1 || StartedByMpiLauncher())
      throw Error(
          "started by an MPI launcher, but this silk was built without MPI (install "
          "libopenmpi-dev, then configure and build again)");
#endif
    return group;
  }();
  return *world;
}

#ifdef SILK_HAVE_MPI

void ProcessGroup::Sum(float* data, size_t count) const {
  if (distributed())
    MPI_Allreduce(MPI_IN_PLACE, data, int(count), MPI_FLOAT, MPI_SUM, MPI_COMM_WORLD);
}
void ProcessGroup::Sum(double* data, size_t count) const {
  if (distributed())
    MPI_Allreduce(MPI_IN_PLACE, data, int(count), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
}
void ProcessGroup::Gather(const float* mine, const std::vector<size_t>& counts, float* all) const {
  if (!distributed()) {
    std::copy(mine, mine + counts.at(0), all);
    return;
  }
  std::vector<int> sizes(counts.begin(), counts.end()), offsets(counts.size(), 0);
  for (size_t r = 1; r < counts.size(); ++r) offsets[r] = offsets[r - 1] + sizes[r - 1];
  MPI_Gatherv(mine, sizes.at(rank_), MPI_FLOAT, all, sizes.data(), offsets.data(), MPI_FLOAT, 0,
              MPI_COMM_WORLD);
}
void ProcessGroup::Broadcast(double* data, size_t count) const {
  if (distributed()) MPI_Bcast(data, int(count), MPI_DOUBLE, 0, MPI_COMM_WORLD);
}
void ProcessGroup::Broadcast(float* data, size_t count) const {
  if (distributed()) MPI_Bcast(data, int(count), MPI_FLOAT, 0, MPI_COMM_WORLD);
}
void ProcessGroup::Barrier() const {
  if (distributed()) MPI_Barrier(MPI_COMM_WORLD);
}
void ProcessGroup::MinMax(uint64_t value, uint64_t* min, uint64_t* max) const {
  *min = *max = value;
  if (!distributed()) return;
  MPI_Allreduce(&value, min, 1, MPI_UINT64_T, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(&value, max, 1, MPI_UINT64_T, MPI_MAX, MPI_COMM_WORLD);
}

void ProcessGroup::Agree(const std::string& failure) const {
  if (!distributed()) return;
  int first = failure.empty() ? size_ : rank_;
  MPI_Allreduce(MPI_IN_PLACE, &first, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  if (first == size_) return;
  if (first != rank_) throw OtherRankFailed();
  throw Error(rank_ > 0 ? "rank " + std::to_string(rank_) + ": " + failure : failure);
}

void ProcessGroup::AbortJob(const std::string& message) const {
  if (!distributed()) return;
  std::fprintf(stderr, "silk train: error: rank %d: %s (ending every rank)\n", rank_,
               message.c_str());
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, 1);
  std::_Exit(1);
}

#else  // a group of one: nothing to exchange

void ProcessGroup::Sum(float*, size_t) const {}
void ProcessGroup::Sum(double*, size_t) const {}
void ProcessGroup::Gather(const float* mine, const std::vector<size_t>& counts, float* all) const {
  std::copy(mine, mine + counts.at(0), all);
}
void ProcessGroup::Broadcast(double*, size_t) const {}
void ProcessGroup::Broadcast(float*, size_t) const {}
void ProcessGroup::Barrier() const {}
void ProcessGroup::MinMax(uint64_t value, uint64_t* min, uint64_t* max) const {
  *min = *max = value;
}
void ProcessGroup::Agree(const std::string&) const {}
void ProcessGroup::AbortJob(const std::string&) const {}

#endif

}  // namespace silk
