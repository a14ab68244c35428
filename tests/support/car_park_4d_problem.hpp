// The 4-D kill tests' problem (issue #36: tests/unit/test_kill_4d.cpp, one process;
// tests/mpi/test_distributed_checkpoint.cpp, under mpirun): the car park (SPEC §9) on the first
// axis of a 4-D state, the other three fast (A = 0.2), lightly driven (noise 0.05) axes of two
// cells each, weighted 10⁻⁵ in D so that the layers' δ are the 1-D car park's: 1 600 cells, the
// separable abstraction, an unbounded reach-avoid formula. Value iteration takes 5 policy steps
// (76 of its 96 sweeps), the interval check 10 sweeps; bound 0.3986 at x0. progress_slack: the
// [synthesis] key's text ("1e-4": the progress optimisation runs; "0" for mpirun, which does not
// apply it).
#pragma once

#include <string>

namespace mlsr::test {

inline std::string car_park_4d_problem(const std::string& progress_slack) {
  return R"(name = "carpark4d"

[model]
A  = [[0.9, 0.0, 0.0, 0.0], [0.0, 0.2, 0.0, 0.0], [0.0, 0.0, 0.2, 0.0], [0.0, 0.0, 0.0, 0.2]]
B  = [[0.5], [0.0], [0.0], [0.0]]
C  = [[1.0, 0.0, 0.0, 0.0]]
Bw = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.05, 0.0, 0.0], [0.0, 0.0, 0.05, 0.0], [0.0, 0.0, 0.0, 0.05]]

[state_space]
lower = [-10.0, -1.0, -1.0, -1.0]
upper = [10.0, 1.0, 1.0, 1.0]
cells = [200, 2, 2, 2]

[inputs]
lower  = [-1.0]
upper  = [1.0]
points = [7]

[spec]
formula = "!p2 U p1"
[spec.regions.p1]
lower = [5.0]
upper = [6.0]
[spec.regions.p2]
lower = [6.0]
upper = [10.0]

[[layers]]
epsilon = 0.5

[[layers]]
epsilon = 0.1984
cover = { lower = [0.0, -1.0, -1.0, -1.0], upper = [10.0, 1.0, 1.0, 1.0] }

[similarity]
D = [[1.0, 0.0, 0.0, 0.0], [0.0, 1e-5, 0.0, 0.0], [0.0, 0.0, 1e-5, 0.0], [0.0, 0.0, 0.0, 1e-5]]

[synthesis]
initial_state = [-8.0, 0.0, 0.0, 0.0]
progress_slack = )" +
         progress_slack + "\n";
}

}  // namespace mlsr::test
