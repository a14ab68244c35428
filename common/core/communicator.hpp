// The collectives a distributed run needs (docs/distributed.md), as an interface so that
// the library does not depend on MPI: cli/mpi_session.cpp implements it with MPI; a run
// without one (nullptr where a Communicator* is taken) is the single-process run.
//
// Every call is collective: all ranks call it in the same order with matching sizes.
// Counts are elements (doubles or bytes as named); the MPI implementation sends pieces
// above 2^30 elements as several messages.
#pragma once

#include <cstdint>
#include <vector>

namespace mlsr {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // In place, element by element over the ranks.
  virtual void max(double* values, int count) = 0;
  virtual void sum(std::int64_t* values, int count) = 0;
  // all (size × count): rank r's `mine` at all + r·count.
  virtual void allgather(const std::int64_t* mine, int count, std::int64_t* all) = 0;
  // Personalised exchange of doubles: send_counts[r] doubles from send + send_offsets[r]
  // go to rank r, which receives them at recv + recv_offsets[this rank].
  virtual void alltoallv(const double* send, const std::vector<std::int64_t>& send_counts,
                         const std::vector<std::int64_t>& send_offsets, double* recv,
                         const std::vector<std::int64_t>& recv_counts,
                         const std::vector<std::int64_t>& recv_offsets) = 0;
  // Rank 0 receives each rank r's `bytes` at recv + offsets[r] (counts[r] bytes); recv and
  // the vectors are only read on rank 0.
  virtual void gather_bytes(const void* send, std::int64_t bytes, void* recv, const std::vector<std::int64_t>& counts,
                            const std::vector<std::int64_t>& offsets) = 0;
};

}  // namespace mlsr
