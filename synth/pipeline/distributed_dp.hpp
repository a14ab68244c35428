// The DP of a distributed synthesis (docs/distributed.md): slab decomposition along axis 0
// (common/model/slab_partition.hpp) with the halo exchange and reductions of DpCommunication.
//
// Input: a Synthesis prepared with a Communicator (s.slab set; its abstraction and
// successors cover the slab; s.layers the whole grid's). Each sweep, every rank r
// receives W on read_r \ slab_r from the ranks owning those cells (read_r: the cells its
// kernel reads, the slab's halo) and sends its own cells to the ranks that read them; the
// sweep's change and monotone flag are reduced (max). Values and policy are then those of
// the single-process Jacobi run bit for bit: every slot's expectation is computed from the
// same numbers in the same order, and every global decision sees the same reduced numbers.
// Output: s.dp on rank 0 holds the whole grid's arrays (gathered slab by slab); on the other
// ranks its arrays are empty (scalars as on rank 0); s.halo_bytes the bytes received by all
// ranks per exchange. settings.checkpoint (checkpoint_stage.hpp): each rank's hooks, for its slab.
#pragma once

#include <functional>

#include "common/core/communicator.hpp"
#include "common/model/slab_partition.hpp"
#include "synth/dp/robust_dp.hpp"

namespace mlsr {

struct Synthesis;

// horizon > 0: also the stored policy's bound within that many steps (synth/dp/horizon_bound.hpp,
// on the slabs, before the gather; s.horizon, whole on rank 0 like s.dp).
void run_distributed_dp(Synthesis& s, const RobustDpSettings& settings, Communicator& comm,
                        std::int64_t horizon = 0, double horizon_margin = 0.0);

// DpCommunication::sum_rows for this rank's slab (whole axis-0 rows of row_cells cells):
// the per-row partials of all ranks are gathered on every rank, which then adds the rows in
// ascending order starting from 0 — exactly `for (row) out += partial[row]` of one process,
// so the sum is bitwise the same for every rank count. Collective (the planning too).
std::function<void(const double*, std::int64_t, int, double*)> make_row_sum(Communicator& comm, CellRange slab,
                                                                            std::int64_t row_cells);

// The halo exchange for this rank: its W covers `slab`, its kernel reads `read` (collective:
// the ranks' ranges are gathered). Counts and offsets in cells, into this rank's W (send)
// and W_read (receive).
struct SlabExchange {
  std::vector<std::int64_t> send_counts, send_offsets, recv_counts, recv_offsets;  // in cells
  std::int64_t halo_cells = 0;  // over all ranks: cells received from another rank per exchange
};
SlabExchange plan_slab_exchange(Communicator& comm, CellRange slab, CellRange read);

}  // namespace mlsr
