// DpCommunication::sum_rows (make_row_sum, synth/pipeline/distributed_dp.hpp) without MPI: R ranks
// simulated by R threads over an in-process Communicator. The distributed sum must equal
// the serial sum of the rows in ascending order bit for bit, for every R and uneven slabs
// (the same check runs under mpirun in tests/mpi).
#include <barrier>
#include <cmath>
#include <cstring>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "common/core/communicator.hpp"
#include "common/model/slab_partition.hpp"
#include "synth/pipeline/distributed_dp.hpp"

namespace {

// R threads; each collective publishes the callers' buffers, waits for all, copies, waits.
struct Board {
  explicit Board(int ranks)
      : size(ranks), sync(ranks), pointers(static_cast<size_t>(ranks)), counts(static_cast<size_t>(ranks)),
        offsets(static_cast<size_t>(ranks)) {}
  int size;
  std::barrier<> sync;
  std::vector<const void*> pointers;
  std::vector<const std::vector<std::int64_t>*> counts, offsets;
};

class ThreadCommunicator final : public mlsr::Communicator {
 public:
  ThreadCommunicator(Board& board, int rank) : board_(board), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return board_.size; }
  void max(double* values, int count) override {
    std::vector<double> mine(values, values + count);
    publish(mine.data());
    for (int r = 0; r < size(); ++r)
      for (int i = 0; i < count; ++i) values[i] = std::max(values[i], static_cast<const double*>(board_.pointers[r])[i]);
    board_.sync.arrive_and_wait();
  }
  void sum(std::int64_t* values, int count) override {
    std::vector<std::int64_t> mine(values, values + count);
    publish(mine.data());
    std::fill(values, values + count, 0);
    for (int r = 0; r < size(); ++r)
      for (int i = 0; i < count; ++i) values[i] += static_cast<const std::int64_t*>(board_.pointers[r])[i];
    board_.sync.arrive_and_wait();
  }
  void allgather(const std::int64_t* mine, int count, std::int64_t* all) override {
    publish(mine);
    for (int r = 0; r < size(); ++r)
      std::memcpy(all + r * count, board_.pointers[static_cast<size_t>(r)], sizeof(std::int64_t) * static_cast<size_t>(count));
    board_.sync.arrive_and_wait();
  }
  void alltoallv(const double* send, const std::vector<std::int64_t>& send_counts,
                 const std::vector<std::int64_t>& send_offsets, double* recv,
                 const std::vector<std::int64_t>& recv_counts, const std::vector<std::int64_t>& recv_offsets) override {
    board_.counts[static_cast<size_t>(rank_)] = &send_counts;
    board_.offsets[static_cast<size_t>(rank_)] = &send_offsets;
    publish(send);
    for (int r = 0; r < size(); ++r) {
      const auto u = static_cast<size_t>(r), me = static_cast<size_t>(rank_);
      EXPECT_EQ((*board_.counts[u])[me], recv_counts[u]) << "send and receive counts disagree";
      std::memcpy(recv + recv_offsets[u], static_cast<const double*>(board_.pointers[u]) + (*board_.offsets[u])[me],
                  sizeof(double) * static_cast<size_t>(recv_counts[u]));
    }
    board_.sync.arrive_and_wait();
  }
  void gather_bytes(const void* send, std::int64_t bytes, void* recv, const std::vector<std::int64_t>& counts,
                    const std::vector<std::int64_t>& offsets) override {
    publish(send);
    if (rank_ == 0)
      for (int r = 0; r < size(); ++r)
        std::memcpy(static_cast<char*>(recv) + offsets[static_cast<size_t>(r)], board_.pointers[static_cast<size_t>(r)],
                    static_cast<size_t>(counts[static_cast<size_t>(r)]));
    (void)bytes;
    board_.sync.arrive_and_wait();
  }

 private:
  void publish(const void* p) {
    board_.pointers[static_cast<size_t>(rank_)] = p;
    board_.sync.arrive_and_wait();
  }
  Board& board_;
  int rank_;
};

TEST(RowSums, EqualTheSerialSumForEveryRankCount) {
  const std::vector<int> cells = {37, 4};  // 37 rows: uneven slabs for every R > 1
  const std::int64_t row_cells = mlsr::slab_row_cells(cells);
  bool order_matters = false;
  for (int k : {1, 2, 5}) {
    std::mt19937_64 rng(77 + static_cast<unsigned>(k));
    std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
    std::uniform_int_distribution<int> exponent(-4, 4);
    std::vector<double> partials(static_cast<size_t>(cells[0] * k));
    for (double& p : partials) p = std::ldexp(mantissa(rng), exponent(rng));
    std::vector<double> serial(static_cast<size_t>(k), 0.0), pairwise(static_cast<size_t>(k), 0.0);
    for (int row = 0; row < cells[0]; ++row)
      for (int c = 0; c < k; ++c) serial[static_cast<size_t>(c)] += partials[static_cast<size_t>(row * k + c)];
    // The test can fail: another order of the same additions gives other bits here.
    for (int c = 0; c < k; ++c) {
      double low = 0.0, high = 0.0;
      for (int row = 0; row < cells[0]; ++row) (row < cells[0] / 2 ? low : high) += partials[static_cast<size_t>(row * k + c)];
      pairwise[static_cast<size_t>(c)] = low + high;
    }
    if (serial != pairwise) order_matters = true;
    for (int ranks : {1, 2, 3, 5}) {
      Board board(ranks);
      std::vector<std::vector<double>> outs(static_cast<size_t>(ranks), std::vector<double>(static_cast<size_t>(k), -1.0));
      std::vector<std::thread> threads;
      for (int r = 0; r < ranks; ++r)
        threads.emplace_back([&, r] {
          ThreadCommunicator comm(board, r);
          const mlsr::CellRange slab = mlsr::slab_of(cells, r, ranks);
          auto sum_rows = mlsr::make_row_sum(comm, slab, row_cells);
          const std::int64_t first = slab.first / row_cells, rows = slab.size() / row_cells;
          sum_rows(partials.data() + first * k, rows, k, outs[static_cast<size_t>(r)].data());
        });
      for (auto& t : threads) t.join();
      for (int r = 0; r < ranks; ++r)
        EXPECT_EQ(outs[static_cast<size_t>(r)], serial) << "k = " << k << ", " << ranks << " ranks, rank " << r;
    }
  }
  EXPECT_TRUE(order_matters) << "test defect: the data do not tell the orders of the additions apart";
}

}  // namespace
