#include "cli/mpi_session.hpp"

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <thread>

#include "common/core/error.hpp"

#ifdef MLSR_HAVE_MPI
#include <mpi.h>
#endif

namespace mlsr::cli {
namespace {

bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(v)) return true;
  return false;
}

#ifdef MLSR_HAVE_MPI

// MPI counts are int: pieces above 2^30 elements go in several messages.
constexpr std::int64_t chunk = std::int64_t{1} << 30;

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void max(double* values, int count) override {
    MPI_Allreduce(MPI_IN_PLACE, values, count, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  }
  void sum(std::int64_t* values, int count) override {
    MPI_Allreduce(MPI_IN_PLACE, values, count, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  }
  void allgather(const std::int64_t* mine, int count, std::int64_t* all) override {
    MPI_Allgather(mine, count, MPI_INT64_T, all, count, MPI_INT64_T, MPI_COMM_WORLD);
  }
  void alltoallv(const double* send, const std::vector<std::int64_t>& send_counts,
                 const std::vector<std::int64_t>& send_offsets, double* recv,
                 const std::vector<std::int64_t>& recv_counts, const std::vector<std::int64_t>& recv_offsets) override {
    // Point to point (pointers instead of int displacements, so no 2^31 limit on arrays).
    requests_.clear();
    for (int r = 0; r < size_; ++r)
      post(recv + recv_offsets[static_cast<size_t>(r)], recv_counts[static_cast<size_t>(r)], MPI_DOUBLE, r, false);
    for (int r = 0; r < size_; ++r)
      post(const_cast<double*>(send + send_offsets[static_cast<size_t>(r)]), send_counts[static_cast<size_t>(r)],
           MPI_DOUBLE, r, true);
    MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
  }
  void gather_bytes(const void* send, std::int64_t bytes, void* recv, const std::vector<std::int64_t>& counts,
                    const std::vector<std::int64_t>& offsets) override {
    requests_.clear();
    if (rank_ == 0)
      for (int r = 0; r < size_; ++r)
        post(static_cast<char*>(recv) + offsets[static_cast<size_t>(r)], counts[static_cast<size_t>(r)], MPI_BYTE, r,
             false);
    post(const_cast<void*>(send), bytes, MPI_BYTE, 0, true);
    MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
  }

 private:
  void post(void* buffer, std::int64_t count, MPI_Datatype type, int peer, bool sending) {
    int type_size = 0;
    MPI_Type_size(type, &type_size);
    char* p = static_cast<char*>(buffer);
    for (std::int64_t done = 0; done < count; done += chunk) {
      const int n = static_cast<int>(std::min(chunk, count - done));
      MPI_Request request;
      if (sending)
        MPI_Isend(p + done * type_size, n, type, peer, 0, MPI_COMM_WORLD, &request);
      else
        MPI_Irecv(p + done * type_size, n, type, peer, 0, MPI_COMM_WORLD, &request);
      requests_.push_back(request);
    }
  }
  int rank_ = 0, size_ = 1;
  std::vector<MPI_Request> requests_;
};

std::unique_ptr<MpiCommunicator> session;

// A broadcast from rank 0 that the others wait for by polling with a sleep: a blocking
// MPI_Bcast spins, and oversubscribed ranks would take rank 0's cores while it computes.
void broadcast_sleeping(void* data, int count, MPI_Datatype type) {
  MPI_Request request;
  MPI_Ibcast(data, count, type, 0, MPI_COMM_WORLD, &request);
  int done = 0;
  MPI_Test(&request, &done, MPI_STATUS_IGNORE);
  while (!done) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
  }
}
#endif

}  // namespace

void start_mpi(int& argc, char**& argv) {
#ifdef MLSR_HAVE_MPI
  if (!launched_by_mpirun()) return;
  MPI_Init(&argc, &argv);
  session = std::make_unique<MpiCommunicator>();
#else
  (void)argc;
  (void)argv;
  // Without MPI every process of `mpirun -np N` would solve the whole problem alone and
  // write the same file: refuse instead (Open MPI's size; other launchers cannot be told).
  const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (launched_by_mpirun() && size && std::atoi(size) > 1)
    throw Error("this mlsr was built without MPI (-DMLSR_MPI=OFF, or libopenmpi-dev missing at configure time); "
                "under mpirun every process would run the whole problem alone: run it without mpirun, or rebuild "
                "with MPI (docs/distributed.md)");
#endif
}

void finish_mpi() {
#ifdef MLSR_HAVE_MPI
  if (!session) return;
  session.reset();
  MPI_Finalize();
#endif
}

Communicator* communicator() {
#ifdef MLSR_HAVE_MPI
  return session.get();
#else
  return nullptr;
#endif
}

bool is_root() { return communicator() == nullptr || communicator()->rank() == 0; }

std::string broadcast_from_root(const std::string& text) {
#ifdef MLSR_HAVE_MPI
  if (!session || session->size() == 1) return text;
  std::int64_t size = static_cast<std::int64_t>(text.size());
  broadcast_sleeping(&size, 1, MPI_INT64_T);
  std::string received = session->rank() == 0 ? text : std::string(static_cast<size_t>(size), '\0');
  // A problem's text is far below MPI's int count limit; checked all the same.
  if (size > std::int64_t{1} << 30)
    throw Error("internal error: a broadcast text of " + std::to_string(size) + " bytes", ErrorKind::internal);
  broadcast_sleeping(received.data(), static_cast<int>(size), MPI_CHAR);
  return received;
#else
  return text;
#endif
}

void abort_all(int code) {
#ifdef MLSR_HAVE_MPI
  if (session && session->size() > 1) MPI_Abort(MPI_COMM_WORLD, code);
#else
  (void)code;
#endif
}

}  // namespace mlsr::cli
