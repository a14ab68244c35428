// A user's program against the installed library: synthesise a problem file and print the
// guaranteed bound at its initial state, then run the refined controller once.
#include <cstdio>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/random_stream.hpp"
#include "verify/refined_controller.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer PROBLEM.toml\n");
    return 1;
  }
  try {
    const mlsr::Problem problem = mlsr::load_problem(argv[1]);
    const mlsr::PolicyTable table = mlsr::make_policy_table(mlsr::synthesize(problem));
    const mlsr::PolicySummary summary = mlsr::summarize_policy(table);
    if (!summary.at_initial_state) {
      std::fprintf(stderr, "the problem names no initial_state\n");
      return 1;
    }
    mlsr::RefinedController controller(table);
    controller.reset(*problem.initial_state);
    std::printf("bound_at_initial_state %.17g\nfirst_input %.17g\n", summary.at_initial_state->lower_bound,
                controller.input()(0));
    return 0;
  } catch (const mlsr::Error& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
}
