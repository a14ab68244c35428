// Under mpirun: checks DpCommunication::sum_rows (make_row_sum, synth/pipeline/distributed_dp.hpp)
// against the serial sum. Every rank draws the same partials for all rows of a grid
// (fixed seed, magnitudes over many orders so that the order of the additions matters),
// passes its slab's rows to the row sum and compares the result with
//   out = 0; for row in 0..rows-1: out += partial[row]
// bit for bit; also checks that a different order would have given a different sum (else
// the test could not fail). Prints "row sums equal" on rank 0 and exits 0 on success.
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "cli/mpi_session.hpp"
#include "common/model/slab_partition.hpp"
#include "synth/pipeline/distributed_dp.hpp"

int main(int argc, char** argv) {
  mlsr::cli::start_mpi(argc, argv);
  mlsr::Communicator* comm = mlsr::cli::communicator();
  if (!comm) {
    std::fprintf(stderr, "row_sum_worker: run it under mpirun\n");
    return 1;
  }
  int failures = 0;
  const std::vector<int> cells = {37, 5};  // 37 rows of 5 cells: uneven slabs for any R > 1
  const std::int64_t row_cells = mlsr::slab_row_cells(cells);
  const mlsr::CellRange slab = mlsr::slab_of(cells, comm->rank(), comm->size());
  auto sum_rows = mlsr::make_row_sum(*comm, slab, row_cells);
  bool order_matters = false;
  for (int k : {1, 3, 7}) {
    std::mt19937_64 rng(20261218 + static_cast<unsigned>(k));
    std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
    std::uniform_int_distribution<int> exponent(-30, 30);
    std::vector<double> partials(static_cast<size_t>(cells[0] * k));
    for (double& p : partials) p = std::ldexp(mantissa(rng), exponent(rng));
    std::vector<double> serial(static_cast<size_t>(k), 0.0), reversed(static_cast<size_t>(k), 0.0);
    for (int row = 0; row < cells[0]; ++row)
      for (int c = 0; c < k; ++c) serial[static_cast<size_t>(c)] += partials[static_cast<size_t>(row * k + c)];
    for (int row = cells[0] - 1; row >= 0; --row)
      for (int c = 0; c < k; ++c) reversed[static_cast<size_t>(c)] += partials[static_cast<size_t>(row * k + c)];
    std::vector<double> out(static_cast<size_t>(k), -1.0);
    const std::int64_t first_row = slab.first / row_cells, rows = slab.size() / row_cells;
    sum_rows(partials.data() + first_row * k, rows, k, out.data());
    for (int c = 0; c < k; ++c) {
      if (out[static_cast<size_t>(c)] != serial[static_cast<size_t>(c)]) {
        std::fprintf(stderr, "rank %d, k = %d, component %d: %.17g != serial %.17g\n", comm->rank(), k, c,
                     out[static_cast<size_t>(c)], serial[static_cast<size_t>(c)]);
        ++failures;
      }
      if (reversed[static_cast<size_t>(c)] != serial[static_cast<size_t>(c)]) order_matters = true;
    }
  }
  if (!order_matters) {
    std::fprintf(stderr, "row_sum_worker: the data do not tell the orders apart (test defect)\n");
    ++failures;
  }
  double any[1] = {static_cast<double>(failures)};
  comm->max(any, 1);
  if (comm->rank() == 0 && any[0] == 0.0) std::printf("row sums equal over %d processes\n", comm->size());
  mlsr::cli::finish_mpi();
  return any[0] == 0.0 ? 0 : 1;
}
