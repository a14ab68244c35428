// `mlsr verify POLICY.h5 [-o VERIFY.h5] [--samples N] [--seed S] [--threads N]
//   [--horizon H] [--every K] [--json]`: Monte-Carlo check of the policy's guarantees
// (SPEC §8, §11). Defaults come from the policy's verify settings. Exit code 2 when a
// bound or an exit rate is violated. Logs on stderr; with --json one object on stdout.
#include <cstdio>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/files/json_values.hpp"
#include "cli/mpi_session.hpp"
#include "common/files/policy_table.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_file.hpp"
#include "verify/verify_report.hpp"

namespace mlsr::cli {

namespace {

struct VerifyCommandOptions {
  std::string policy, output;
  std::int64_t samples = 0, horizon = 0, seed = -1;
  int threads = 0, every = 1;
  bool json = false;
};

void print_verify_text(const PolicyTable& table, const VerifyOptions& options, const VerifyResult& r,
                       const VerifyCommandOptions& command) {
  const VerifyCommandOptions* o = &command;
  const int L = table.num_layers();
  std::printf("%s: %zu initial states, %lld samples each: %s\n", o->policy.c_str(), r.states.size(),
              static_cast<long long>(options.samples), r.pass ? "PASS" : "FAIL");
  for (const auto& st : r.states)  // per state for a few states (a cell-centre check has thousands)
    if (st.steps.count > 0 && r.states.size() <= 16)
      std::printf("  x0 = %s: steps to acceptance mean %.2f, median %d, 95%% %d (%lld accepted runs)\n",
                  to_json(st.x0).dump().c_str(), st.steps.mean, st.steps.p50(), st.steps.p95(),
                  static_cast<long long>(st.steps.count));
  if (r.checked_horizon > 0)
    std::printf("  judged against the bounds within %lld steps (runs of at most %lld steps)\n",
                static_cast<long long>(r.checked_horizon), static_cast<long long>(options.horizon));
  else
    std::printf("  judged against the bounds on \"eventually\" (the policy file states no bound within %lld steps)\n",
                static_cast<long long>(options.horizon));
  for (const auto& st : r.states)
    if (!st.pass)
      std::printf("  violated: x0 = %s bound %.6f > ci_high %.6f (empirical %.6f; bound on \"eventually\" %.6f)\n",
                  to_json(st.x0).dump().c_str(), st.checked_bound, st.interval.high, st.empirical, st.lower_bound);
  for (int a = 0; a < L; ++a)
    for (int b = 0; b < L; ++b) {
      const auto k = static_cast<size_t>(a * L + b);
      std::printf("  exits %d→%d: %lld of %lld steps, rate %.6f [%.6f, %.6f], δ %.6f%s%s\n", a + 1, b + 1,
                  static_cast<long long>(r.exits.exits[k]), static_cast<long long>(r.exits.steps[k]),
                  r.exit_rate(a, b), r.exit_ci_low(a, b), r.exit_ci_high(a, b), r.delta(a, b),
                  r.exit_pass[k] ? "" : "  VIOLATED",
                  r.exits.coupled_exits[k] > 0 ? "  (exits under a holding coupling!)" : "");
    }
  if (r.reduced)
    std::printf("  reduction R_r: %lld exits of %lld steps, rate %.6f [%.6f, %.6f], δ_r %.3g, %lld with the "
                "truncation holding, %lld clamped inputs in relation, max ‖e⁺‖/ε_r %.4f%s\n",
                static_cast<long long>(r.exits.reduction_exits), static_cast<long long>(r.exits.reduction_steps),
                r.reduction_exit_rate, r.reduction_ci_low, r.reduction_ci_high, r.reduction_delta,
                static_cast<long long>(r.exits.reduction_truncated_exits),
                static_cast<long long>(r.exits.reduction_clamped), r.exits.reduction_max_ratio,
                r.reduction_exit_pass && r.reduction_sound ? "" : "  VIOLATED");
  if (!table.K.empty())
    std::printf("  interface u = û + K (x − x̂): %lld applied inputs outside U in relation (must be 0), %lld clamped "
                "in all%s\n",
                static_cast<long long>(r.exits.input_violations), static_cast<long long>(r.exits.inputs_clamped),
                r.inputs_sound ? "" : "  VIOLATED");
  if (!o->output.empty()) std::printf("wrote %s\n", o->output.c_str());
}

// Runs the check; 2 when a guarantee was violated, else 0.
int run_verify(const VerifyCommandOptions& command) {
  const VerifyCommandOptions* o = &command;
  const PolicyTable table = read_policy_file(o->policy);
  VerifyOptions options = default_verify_options(table);
  if (o->samples > 0) options.samples = o->samples;
  if (o->seed >= 0) options.seed = static_cast<std::uint64_t>(o->seed);
  if (o->horizon > 0) options.horizon = o->horizon;
  options.threads = o->threads;
  options.every = o->every;
  // Under mpirun the initial states are split over the processes (docs/distributed.md);
  // every rank ends with the whole result; rank 0 prints and writes.
  options.communicator = communicator();
  options.progress = is_root();
  const VerifyResult r = verify_policy(table, options);
  if (!is_root()) return r.pass ? 0 : 2;
  if (!o->output.empty()) write_verify_file(o->output, table, r);

  if (o->json)
    std::cout << to_json(VerifyReport{&table, &options, &r, o->output}).dump(2) << "\n";
  else
    print_verify_text(table, options, r, command);
  if (!r.pass) {
    std::cerr << "mlsr verify: a guarantee was violated\n";
    return 2;
  }
  return 0;
}

}  // namespace

void add_verify_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<VerifyCommandOptions>();
  auto* sub = app.add_subcommand("verify", "Monte-Carlo check of a policy's guarantees on the real system");
  sub->add_option("POLICY", o->policy, "policy file (HDF5, from `mlsr synth`)")->required();
  sub->add_option("-o,--output", o->output, "write the measurements to this file (HDF5)");
  sub->add_option("--samples", o->samples, "trajectories per initial state (default: the policy's)")->check(CLI::PositiveNumber);
  sub->add_option("--seed", o->seed, "random seed (default: the policy's)")->check(CLI::NonNegativeNumber);
  sub->add_option("--threads", o->threads, "OpenMP threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--horizon", o->horizon, "maximal steps per trajectory (default: the policy's)")->check(CLI::PositiveNumber);
  sub->add_option("--every", o->every, "check every K-th cell centre (default 1)")->check(CLI::PositiveNumber);
  sub->add_flag("--json", o->json, "print one JSON object on stdout");
  sub->callback([o, &exit_code] {
    const int code = run_verify(*o);
    if (code != 0) exit_code = code;
  });
}

}  // namespace mlsr::cli
