// The toy reduced problems of the reduction tests: 3-D systems reduced to (x1, x2), one input,
// "!bad U goal".
// - coupled_problem: x3 coupled back strongly (A31 = 0.2, A13 = 0.3) with its own noise; 24 × 24
//   cells of x_r. `extra_reduction` is the rest of the [reduction] table, `extra` further tables
//   appended at the end (e.g. [similarity] or [interface]).
// - combination_problem: coupled_problem with a weakly coupled x3 (A31 = 0.02, A13 = A23 = 0.05,
//   B3 = 0.05, its noise 0.05), 48 × 48 cells, U = [−2, 2], the goal [1, 3.5]², δ_r budget 0.01
//   and layer ε given: small ε_r (≈ 0.04 for a box) and informative bounds (0.5–0.9 at x0), for
//   the combinations of grid relations and interfaces with R_r.
#pragma once

#include <string>

namespace mlsr::test {

inline std::string coupled_problem(const std::string& extra_reduction = "shape = \"box\"\ntruncation = 0.02",
                                   const std::string& extra = "") {
  return R"(
name = "coupled3d_box"
[model]
A = [[0.8, 0.1, 0.3], [0.0, 0.7, 0.2], [0.2, 0.0, 0.5]]
B = [[0.5], [0.3], [0.2]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
Bw = [[0.4, 0.0], [0.0, 0.4], [0.15, 0.0]]
[reduction]
projection = [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]
)" + extra_reduction + R"(
[state_space]
lower = [-4.0, -4.0]
upper = [4.0, 4.0]
cells = [24, 24]
[inputs]
lower = [-1.0]
upper = [1.0]
points = [5]
[spec]
formula = "!bad U goal"
[spec.regions.goal]
lower = [1.0, 1.0]
upper = [3.0, 3.0]
[spec.regions.bad]
lower = [-4.0, 2.0]
upper = [0.0, 4.0]
[[layers]]
epsilon = 0.3
[synthesis]
initial_state = [-1.0, -1.0, 0.0]
[verify]
samples = 400
horizon = 200
initial_states = [[-1.0, -1.0, 0.0], [0.0, 0.5, 0.0], [2.0, -2.0, 0.0]]
)" + extra;
}

inline std::string combination_problem(const std::string& extra_reduction, double epsilon, const std::string& extra = "") {
  std::string text = coupled_problem("truncation = 0.01\n" + extra_reduction, extra);
  const auto swap = [&text](const std::string& from, const std::string& to) { text.replace(text.find(from), from.size(), to); };
  swap("coupled3d_box", "combo3d");
  swap("[[0.8, 0.1, 0.3], [0.0, 0.7, 0.2], [0.2, 0.0, 0.5]]", "[[0.8, 0.1, 0.05], [0.0, 0.7, 0.05], [0.02, 0.0, 0.5]]");
  swap("[[0.5], [0.3], [0.2]]", "[[0.5], [0.3], [0.05]]");
  swap("[0.15, 0.0]]", "[0.05, 0.0]]");
  swap("cells = [24, 24]", "cells = [48, 48]");
  swap("lower = [-1.0]\nupper = [1.0]", "lower = [-2.0]\nupper = [2.0]");
  swap("upper = [3.0, 3.0]", "upper = [3.5, 3.5]");
  swap("epsilon = 0.3", "epsilon = " + std::to_string(epsilon));
  return text;
}

}  // namespace mlsr::test
