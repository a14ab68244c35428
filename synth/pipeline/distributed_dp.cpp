#include "synth/pipeline/distributed_dp.hpp"

#include <algorithm>
#include <cstring>
#include <memory>

#include "common/core/error.hpp"
#include "synth/dp/horizon_bound.hpp"
#include "synth/pipeline/synthesis_dp.hpp"
#include "synth/pipeline/synthesis_state.hpp"

namespace mlsr {
namespace {

LayerStructure slab_layers(const LayerStructure& all, CellRange slab) {
  LayerStructure local;
  local.num_layers = all.num_layers;
  local.state_present = all.state_present;
  local.switching = all.switching;
  auto cut = [&](const auto& v) {
    using V = std::decay_t<decltype(v)>;
    return v.empty() ? V{} : V(v.begin() + slab.first, v.begin() + slab.end);
  };
  for (const auto& c : all.cell_present) local.cell_present.push_back(cut(c));
  for (const auto& f : all.fixed_next) local.fixed_next.push_back(cut(f));
  return local;
}

// Rank 0 assembles L·Q blocks of N cells from the ranks' blocks of their slab's cells.
template <class T>
std::vector<T> gather_blocks(Communicator& comm, const std::vector<T>& local, std::int64_t blocks,
                             const std::vector<std::int64_t>& slabs, std::int64_t num_cells) {
  const int R = comm.size();
  const std::int64_t mine = slabs[2 * comm.rank() + 1] - slabs[2 * comm.rank()];
  ensure(static_cast<std::int64_t>(local.size()) == blocks * mine, "distributed DP: slab result size");
  std::vector<T> all;
  if (comm.rank() == 0) all.resize(static_cast<size_t>(blocks * num_cells));
  std::vector<std::int64_t> counts(static_cast<size_t>(R)), offsets(static_cast<size_t>(R));
  for (std::int64_t b = 0; b < blocks; ++b) {
    for (int r = 0; r < R; ++r) {
      counts[static_cast<size_t>(r)] = (slabs[2 * r + 1] - slabs[2 * r]) * static_cast<std::int64_t>(sizeof(T));
      offsets[static_cast<size_t>(r)] = (b * num_cells + slabs[2 * r]) * static_cast<std::int64_t>(sizeof(T));
    }
    comm.gather_bytes(local.data() + b * mine, mine * static_cast<std::int64_t>(sizeof(T)),
                      comm.rank() == 0 ? static_cast<void*>(all.data()) : nullptr, counts, offsets);
  }
  return all;
}

}  // namespace

SlabExchange plan_slab_exchange(Communicator& comm, CellRange slab, CellRange read) {
  const int R = comm.size();
  const std::int64_t mine[4] = {slab.first, slab.end, read.first, read.end};
  std::vector<std::int64_t> all(static_cast<size_t>(4 * R));
  comm.allgather(mine, 4, all.data());
  SlabExchange x;
  x.send_counts.assign(static_cast<size_t>(R), 0);
  x.send_offsets.assign(static_cast<size_t>(R), 0);
  x.recv_counts.assign(static_cast<size_t>(R), 0);
  x.recv_offsets.assign(static_cast<size_t>(R), 0);
  for (int r = 0; r < R; ++r) {
    const std::int64_t* o = &all[static_cast<size_t>(4 * r)];
    // I send my slab ∩ r's read range; I receive r's slab ∩ my read range.
    const std::int64_t s0 = std::max(slab.first, o[2]), s1 = std::min(slab.end, o[3]);
    if (s1 > s0) {
      x.send_counts[static_cast<size_t>(r)] = s1 - s0;
      x.send_offsets[static_cast<size_t>(r)] = s0 - slab.first;
    }
    const std::int64_t r0 = std::max(o[0], read.first), r1 = std::min(o[1], read.end);
    if (r1 > r0) {
      x.recv_counts[static_cast<size_t>(r)] = r1 - r0;
      x.recv_offsets[static_cast<size_t>(r)] = r0 - read.first;
    }
    // Halo over all ranks: rank r's read range outside its own slab.
    const std::int64_t inside = std::max<std::int64_t>(0, std::min(o[1], o[3]) - std::max(o[0], o[2]));
    x.halo_cells += (o[3] - o[2]) - inside;
  }
  return x;
}

std::function<void(const double*, std::int64_t, int, double*)> make_row_sum(Communicator& comm, CellRange slab,
                                                                            std::int64_t row_cells) {
  ensure(row_cells > 0 && slab.first % row_cells == 0 && slab.end % row_cells == 0,
         "row sums: a slab is whole axis-0 rows");
  const int R = comm.size();
  const std::int64_t mine[2] = {slab.first / row_cells, slab.end / row_cells};
  std::vector<std::int64_t> rows(static_cast<size_t>(2 * R));
  comm.allgather(mine, 2, rows.data());
  for (int r = 0; r + 1 < R; ++r)
    ensure(rows[static_cast<size_t>(2 * r + 1)] == rows[static_cast<size_t>(2 * r + 2)],
           "row sums: the slabs ascend with the rank and leave no gap");
  // The buffers live as long as the function (copies share them); they grow to the largest
  // k seen and are not reallocated after that.
  struct State {
    std::vector<std::int64_t> rows, send_counts, send_offsets, recv_counts, recv_offsets;
    std::vector<double> all;
  };
  auto state = std::make_shared<State>();
  state->rows = std::move(rows);
  state->send_counts.assign(static_cast<size_t>(R), 0);
  state->send_offsets.assign(static_cast<size_t>(R), 0);
  state->recv_counts.assign(static_cast<size_t>(R), 0);
  state->recv_offsets.assign(static_cast<size_t>(R), 0);
  const std::int64_t my_rows = mine[1] - mine[0];
  return [&comm, state, my_rows, R](const double* partials, std::int64_t count_rows, int k, double* out) {
    ensure(count_rows == my_rows && k >= 0, "row sums: one partial per row of this rank's slab");
    State& st = *state;
    const std::int64_t first = st.rows.front(), total = st.rows.back() - first;
    if (static_cast<std::int64_t>(st.all.size()) < total * k) st.all.resize(static_cast<size_t>(total * k));
    // Every rank sends its rows to every rank (an allgatherv through the personalised exchange).
    for (int r = 0; r < R; ++r) {
      const auto u = static_cast<size_t>(r);
      st.send_counts[u] = my_rows * k;
      st.recv_counts[u] = (st.rows[2 * u + 1] - st.rows[2 * u]) * k;
      st.recv_offsets[u] = (st.rows[2 * u] - first) * k;
    }
    comm.alltoallv(partials, st.send_counts, st.send_offsets, st.all.data(), st.recv_counts, st.recv_offsets);
    // Rows in ascending order: the additions of one process summing its row partials.
    for (int c = 0; c < k; ++c) out[c] = 0.0;
    for (std::int64_t row = 0; row < total; ++row)
      for (int c = 0; c < k; ++c) out[c] += st.all[static_cast<size_t>(row * k + c)];
  };
}

void run_distributed_dp(Synthesis& s, const RobustDpSettings& settings, Communicator& comm, std::int64_t horizon,
                        double horizon_margin) {
  ensure(s.slab.has_value(), "distributed DP without a slab");
  const CellRange slab = *s.slab;
  const CellRange read = std::visit(
      Overloaded{[](const SnappedAbstraction& a) { return CellRange{a.read_first, a.read_first + a.read_cells}; },
                 [](const Abstraction& a) { return CellRange{a.column_offset, a.column_offset + a.read_cells}; },
                 [&](const SeparableAbstraction& a) {
                   const std::int64_t row_cells = slab_row_cells(s.grid.cells);
                   return CellRange{a.read_first_row * row_cells, (a.read_first_row + a.read_rows) * row_cells};
                 },
                 [](const BlockAbstraction& a) { return CellRange{a.read_first, a.read_first + a.read_cells}; }},
      s.abstraction);
  const SlabExchange x = plan_slab_exchange(comm, slab, read);
  const int K = s.layers.num_layers * std::max(s.dfa.num_active(), 0);
  s.halo_bytes = x.halo_cells * K * static_cast<std::int64_t>(sizeof(double));

  DpCommunication communication;
  communication.read_cells = read.size();
  // In doubles: K per cell (fixed for the run, so no allocation per sweep).
  std::vector<std::int64_t> sc(x.send_counts), so(x.send_offsets), rc(x.recv_counts), ro(x.recv_offsets);
  for (auto* v : {&sc, &so, &rc, &ro})
    for (auto& e : *v) e *= K;
  communication.exchange = [&](const double* local, int k, double* W_read) {
    ensure(k == K, "distributed DP: K value vectors per cell");
    comm.alltoallv(local, sc, so, W_read, rc, ro);
  };
  communication.max = [&comm](double* values, int count) { comm.max(values, count); };
  communication.sum_rows = make_row_sum(comm, slab, slab_row_cells(s.grid.cells));
  RobustDpSettings local_settings = settings;
  local_settings.communication = &communication;
  if (comm.rank() != 0) local_settings.progress = false;
  const LayerStructure layers = slab_layers(s.layers, slab);
  RobustDpResult r = solve_robust_dp(s, layers, local_settings);
  local_settings.checkpoint = nullptr;  // the checkpoints are the DP's (settings.checkpoint), not the bound's
  s.horizon = HorizonBound{};
  if (horizon > 0) s.horizon = horizon_bound(dp_model_of(s), layers, r, local_settings, horizon, horizon_margin);

  // A distributed synthesis solves once (under mpirun only `synth` runs, without a layer
  // search): the slab's abstraction and ε-successors are freed before rank 0 gathers the
  // whole grid's arrays, so that its peak stays that of the DP. The block mode keeps its
  // rows (per block, whole on every rank; the report and the policy file name the blocks
  // and count the work) and frees its work arrays (over the read cells), with the
  // multiply-adds of all ranks.
  if (auto* block = std::get_if<BlockAbstraction>(&s.abstraction)) {
    auto done = static_cast<std::int64_t>(block->multiply_adds_done());
    auto horizon_done = static_cast<std::int64_t>(s.horizon.block_multiply_adds);
    comm.sum(&done, 1);
    comm.sum(&horizon_done, 1);
    s.horizon.block_multiply_adds = static_cast<double>(horizon_done);
    block->release_work(done);
  } else {
    s.abstraction = Abstraction{};
  }
  std::vector<EpsilonSuccessors>().swap(s.successors);

  std::vector<std::int64_t> slabs(static_cast<size_t>(2 * comm.size()));
  const std::int64_t mine[2] = {slab.first, slab.end};
  comm.allgather(mine, 2, slabs.data());
  const std::int64_t N = s.grid.num_cells;
  const std::int64_t blocks = static_cast<std::int64_t>(r.num_layers) * r.num_states;
  r.value = gather_blocks(comm, r.value, blocks, slabs, N);
  r.input = gather_blocks(comm, r.input, blocks, slabs, N);
  r.next_layer = gather_blocks(comm, r.next_layer, blocks, slabs, N);
  // The upper values of the interval check (same layout; empty where it did not pass —
  // the same on every rank, as upper_certified is reduced).
  if (!r.upper_value.empty()) r.upper_value = gather_blocks(comm, r.upper_value, blocks, slabs, N);
  if (horizon > 0) s.horizon.value = gather_blocks(comm, s.horizon.value, blocks, slabs, N);
  r.num_cells = N;
  s.dp = std::move(r);
}

}  // namespace mlsr
