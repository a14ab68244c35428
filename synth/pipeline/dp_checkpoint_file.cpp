// The checkpoint file (dp_checkpoint_file.hpp): root attributes mlsr_version, problem (the
// text without its leading comment lines), dp_inputs and format; /state/* the DpCheckpointState's arrays and scalars by their
// names (docs/checkpoint.md).
#include "synth/pipeline/dp_checkpoint_file.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "common/core/error.hpp"
#include "common/files/hdf5_io.hpp"
#include "mlsr/version.hpp"

namespace mlsr {
namespace {

constexpr const char* checkpoint_format = "mlsr-dp-checkpoint 1";

std::string number(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

// The solver's settings that decide its numbers, as "key=value" words.
std::string settings_text(const RobustDpSettings& dp) {
  std::ostringstream t;
  t << "tolerance=" << number(dp.tolerance) << " max_iterations=" << dp.max_iterations
    << " gauss_seidel=" << dp.gauss_seidel << " extrapolate=" << dp.extrapolate
    << " extrapolation_damping=" << number(dp.extrapolation_damping)
    << " extrapolation_ratio_spread=" << number(dp.extrapolation_ratio_spread) << " upper_bound=" << dp.upper_bound
    << " upper_rounds=" << dp.upper_rounds << " policy_steps=" << dp.policy_steps
    << " policy_start=" << number(dp.policy_start) << " policy_margin=" << number(dp.policy_margin)
    << " policy_min_remaining=" << dp.policy_min_remaining << " policy_forcing=" << number(dp.policy_forcing)
    << " policy_restart=" << dp.policy_restart << " policy_max_sweeps=" << dp.policy_max_sweeps
    << " row_cells=" << dp.row_cells << " force_policy_evaluation=" << dp.force_policy_evaluation
    << " min_parallel_cells=" << dp.min_parallel_cells;
  return t.str();
}

// The first word where two identity texts differ ("a" vs "b"), for the refusal.
std::string first_difference(const std::string& stored, const std::string& here) {
  std::istringstream a(stored), b(here);
  std::string x, y;
  while (true) {
    const bool more_a = static_cast<bool>(a >> x), more_b = static_cast<bool>(b >> y);
    if (!more_a && !more_b) return "";
    if (!more_a) x = "(nothing)";
    if (!more_b) y = "(nothing)";
    if (x != y) return "the checkpoint has " + x + ", this run " + y;
  }
}

void write_state(Hdf5Writer& f, const DpCheckpointState& c) {
  const auto n = static_cast<std::int64_t>(c.V.size());
  f.scalar("/state/phase", static_cast<std::int64_t>(c.phase));
  for (const auto& [name, value] :
       {std::pair<const char*, std::int64_t>{"cells", c.cells}, {"layers", c.layers}, {"active_states", c.active_states},
        {"inputs", c.inputs}, {"plain", c.plain}, {"policy_wait", c.policy_wait}, {"policy_backoff", c.policy_backoff},
        {"run_count", c.run_count}, {"ratio_count", c.ratio_count}, {"iterations", c.iterations},
        {"extrapolations_accepted", c.extrapolations_accepted}, {"extrapolations_rejected", c.extrapolations_rejected},
        {"policy_steps_accepted", c.policy_steps_accepted}, {"policy_steps_rejected", c.policy_steps_rejected},
        {"policy_sweeps", c.policy_sweeps}, {"certified", c.certified}, {"ended_by_policy_step", c.ended_by_policy_step},
        {"converged", c.converged}})
    f.scalar(std::string("/state/") + name, value);
  for (const auto& [name, value] :
       {std::pair<const char*, double>{"theta", c.theta}, {"previous_change", c.previous_change},
        {"previous_ratio", c.previous_ratio}, {"step_margin", c.step_margin}, {"step_taken_at", c.step_taken_at},
        {"residual", c.residual}})
    f.scalar(std::string("/state/") + name, value);
  f.array("/state/V", c.V, {n});
  f.array("/state/difference", c.difference, {n});
  f.array("/state/previous_difference", c.previous_difference, {n});
  if (!c.saved_V.empty()) f.array("/state/saved_V", c.saved_V, {n});
  f.array("/state/choice_input", c.choice_input, {n});
  f.array("/state/choice_layer", c.choice_layer, {n});
  f.array("/state/run", c.run, {static_cast<std::int64_t>(c.run.size())});
  f.array("/state/ratios", c.ratios, {static_cast<std::int64_t>(c.ratios.size())});
}

DpCheckpointState read_state(const Hdf5Reader& f) {
  DpCheckpointState c;
  const std::int64_t phase = f.integer("/state/phase");
  if (phase != 1 && phase != 2) throw Error(f.path() + ": /state/phase is " + std::to_string(phase) + "; expected 1 or 2");
  c.phase = static_cast<DpCheckpointPhase>(phase);
  auto integer = [&](const char* name) { return f.integer(std::string("/state/") + name); };
  auto real = [&](const char* name) { return f.scalar(std::string("/state/") + name); };
  c.cells = integer("cells");
  c.layers = integer("layers");
  c.active_states = integer("active_states");
  c.inputs = integer("inputs");
  c.plain = integer("plain");
  c.policy_wait = integer("policy_wait");
  c.policy_backoff = integer("policy_backoff");
  c.run_count = integer("run_count");
  c.ratio_count = integer("ratio_count");
  c.iterations = integer("iterations");
  c.extrapolations_accepted = integer("extrapolations_accepted");
  c.extrapolations_rejected = integer("extrapolations_rejected");
  c.policy_steps_accepted = integer("policy_steps_accepted");
  c.policy_steps_rejected = integer("policy_steps_rejected");
  c.policy_sweeps = integer("policy_sweeps");
  c.certified = integer("certified") != 0;
  c.ended_by_policy_step = integer("ended_by_policy_step") != 0;
  c.converged = integer("converged") != 0;
  c.theta = real("theta");
  c.previous_change = real("previous_change");
  c.previous_ratio = real("previous_ratio");
  c.step_margin = real("step_margin");
  c.step_taken_at = real("step_taken_at");
  c.residual = real("residual");
  c.V = f.doubles("/state/V");
  c.difference = f.doubles("/state/difference");
  c.previous_difference = f.doubles("/state/previous_difference");
  if (f.has("/state/saved_V")) c.saved_V = f.doubles("/state/saved_V");
  c.choice_input = f.ints("/state/choice_input");
  c.choice_layer = f.ints("/state/choice_layer");
  c.run = f.doubles("/state/run");
  c.ratios = f.doubles("/state/ratios");
  return c;
}

// Throws the refusal of a checkpoint whose identity differs from this run's.
void check_identity(const Hdf5Reader& f, const CheckpointIdentity& id) {
  const std::string path = f.path();
  const std::string fix = "; run with another --checkpoint folder, or remove it to start afresh";
  if (!f.has_attribute("format") || f.attribute("format") != checkpoint_format)
    throw Error(path + " is not an mlsr checkpoint (format '" + (f.has_attribute("format") ? f.attribute("format") : "") +
                "'; expected '" + checkpoint_format + "')" + fix);
  if (f.attribute("mlsr_version") != id.mlsr_version)
    throw Error(path + " was written by mlsr " + f.attribute("mlsr_version") + ", this is mlsr " + id.mlsr_version +
                ": a checkpoint resumes only with the same version" + fix);
  if (f.attribute("problem") != id.problem_text)
    throw Error(path + " is the checkpoint of another problem (its problem text differs from this one's)" + fix);
  const std::string stored = f.attribute("dp_inputs");
  if (stored != id.dp_inputs)
    throw Error(path + " was written for other DP inputs (" + first_difference(stored, id.dp_inputs) + ")" + fix);
}

// The problem's text without its leading comment lines (and blank lines among them): a problem
// written by the layer search (tuned_problem.hpp) starts with a comment naming the search's
// seconds, which differ between a run and its rerun that chose the same layers. A comment carries
// no meaning in TOML, and the first lines cannot lie inside a multi-line string, so the rest
// identifies the problem as the whole text did.
std::string without_leading_comments(const std::string& text) {
  size_t at = 0;
  while (at < text.size()) {
    const size_t end = std::min(text.find('\n', at), text.size());
    const size_t first = text.find_first_not_of(" \t\r", at);
    if (first < end && text[first] != '#') break;
    at = end + 1;
  }
  return at < text.size() ? text.substr(at) : std::string();
}

}  // namespace

CheckpointIdentity checkpoint_identity(const Synthesis& s, const RobustDpSettings& dp, const Communicator* comm) {
  std::ostringstream t;
  const bool distributed = comm && s.slab;
  if (distributed)
    t << "processes=" << comm->size() << " process=" << comm->rank() << " slab=" << s.slab->first << "-" << s.slab->end
      << " ";
  t << "cells=" << s.grid.num_cells << " inputs=" << s.inputs.rows() << " dfa_states=" << s.dfa.num_states
    << " layers=" << s.layers.num_layers << " method=" << abstraction_method_name(s.choice.method) << " delta=";
  for (Eigen::Index i = 0; i < s.delta.rows(); ++i)
    for (Eigen::Index j = 0; j < s.delta.cols(); ++j) t << (i + j > 0 ? "," : "") << number(s.delta(i, j));
  t << " " << settings_text(dp);
  return CheckpointIdentity{version_string, without_leading_comments(s.problem.source_text), t.str(), distributed ? comm->rank() : 0,
                            distributed ? comm->size() : 1};
}

std::string checkpoint_file(const std::string& dir, int rank, int ranks) {
  const std::string name = ranks > 1 ? "dp_state.rank" + std::to_string(rank) + ".h5" : "dp_state.h5";
  return (std::filesystem::path(dir) / name).string();
}

void write_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id, const DpCheckpointState& state,
                         const std::function<bool(bool)>& all_written) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("cannot create the checkpoint folder '" + dir + "': " + ec.message());
  AtomicFile atomic(checkpoint_file(dir, id.rank, id.ranks));
  auto fill = [&](const std::string& temporary) {
    Hdf5Writer f(temporary);
    f.attribute("format", checkpoint_format);
    f.attribute("mlsr_version", id.mlsr_version);
    f.attribute("problem", id.problem_text);
    f.attribute("dp_inputs", id.dp_inputs);
    write_state(f, state);
    f.close();
  };
  if (!all_written) {
    atomic.write(fill);
    atomic.commit();
    return;
  }
  try {
    atomic.write(fill);
  } catch (const Error&) {
    all_written(false);  // the other ranks keep their previous files too
    throw;
  }
  if (!all_written(true))
    throw Error("the checkpoint in '" + dir + "' was not updated: another process could not write its part (its message "
                "says why); each process kept its previous checkpoint");
  atomic.commit();
}

std::optional<DpCheckpointState> read_dp_checkpoint(const std::string& dir, const CheckpointIdentity& id) {
  const std::string path = checkpoint_file(dir, id.rank, id.ranks);
  std::error_code ec;
  const std::string other = id.ranks > 1 ? checkpoint_file(dir) : checkpoint_file(dir, 0, 2);
  if (std::filesystem::exists(other, ec))
    throw Error("cannot resume from the checkpoint '" + dir + "': it holds " + other + ", the checkpoint of a run " +
                (id.ranks > 1 ? "in one process; this run has " + std::to_string(id.ranks) + " processes (mpirun)"
                              : "under mpirun; this run is in one process") +
                ": resume it with the number of processes that wrote it, or remove the folder to start afresh");
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  try {
    const Hdf5Reader f(path);
    if (!f.sealed()) throw Error(path + " has no seal (mlsr writes every checkpoint sealed): refused");
    check_identity(f, id);
    return read_state(f);
  } catch (const Error& e) {
    throw Error("cannot resume from the checkpoint '" + dir + "': " + e.what());
  }
}

void remove_checkpoint(const std::string& dir, int rank, int ranks) {
  std::error_code ec;
  std::filesystem::remove(checkpoint_file(dir, rank, ranks), ec);
  if (std::filesystem::is_empty(dir, ec)) std::filesystem::remove(dir, ec);
}

}  // namespace mlsr
