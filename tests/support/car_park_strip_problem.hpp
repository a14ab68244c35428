// The kill tests' problems (issue #36: tests/slow/test_kill_4d.cpp, one process;
// tests/mpi/test_distributed_checkpoint.cpp, under mpirun): the car park (SPEC §9) on the first
// axis of a `dims`-D state, the other axes fast (A = 0.2), lightly driven (noise 0.05) and of two
// cells each, weighted 10⁻⁵ in D so that the layers' δ are about the 1-D car park's:
// 200 × 2^(dims−1) cells, the separable abstraction, an unbounded reach-avoid formula. 4-D: value
// iteration takes 5 policy steps (76 of its 96 sweeps), the interval check 10 sweeps, bound
// 0.3986 at x0 (0.3979 after the progress optimisation); 2-D: 5 steps (77 of 97), 8 sweeps,
// 0.3988. progress_slack: the [synthesis] key's text ("1e-4": the
// progress optimisation runs; "0" for mpirun, which does not apply it).
#pragma once

#include <string>

namespace mlsr::test {

inline std::string car_park_strip_problem(int dims, const std::string& progress_slack) {
  // A row of `dims` numbers: `first`, then `rest`.
  auto row = [dims](const std::string& first, const std::string& rest) {
    std::string r = "[" + first;
    for (int k = 1; k < dims; ++k) r += ", " + rest;
    return r + "]";
  };
  // A diagonal matrix diag(first, rest, …, rest).
  auto diagonal = [dims](const std::string& first, const std::string& rest) {
    std::string m = "[";
    for (int i = 0; i < dims; ++i) {
      m += i ? ", [" : "[";
      for (int j = 0; j < dims; ++j) m += (j ? ", " : "") + (i != j ? std::string("0.0") : i ? rest : first);
      m += "]";
    }
    return m + "]";
  };
  std::string zeros_b;
  for (int k = 0; k < dims; ++k) zeros_b += (k ? ", [" : "[") + std::string(k ? "0.0" : "0.5") + "]";
  return "name = \"carpark" + std::to_string(dims) + "d_strip\"\n\n[model]\nA  = " + diagonal("0.9", "0.2") +
         "\nB  = [" + zeros_b + "]\nC  = [" + row("1.0", "0.0") + "]\nBw = " + diagonal("1.0", "0.05") +
         "\n\n[state_space]\nlower = " + row("-10.0", "-1.0") + "\nupper = " + row("10.0", "1.0") +
         "\ncells = " + row("200", "2") +
         "\n\n[inputs]\nlower  = [-1.0]\nupper  = [1.0]\npoints = [7]\n\n"
         "[spec]\nformula = \"!p2 U p1\"\n[spec.regions.p1]\nlower = [5.0]\nupper = [6.0]\n"
         "[spec.regions.p2]\nlower = [6.0]\nupper = [10.0]\n\n"
         "[[layers]]\nepsilon = 0.5\n\n[[layers]]\nepsilon = 0.1984\ncover = { lower = " + row("0.0", "-1.0") +
         ", upper = " + row("10.0", "1.0") + " }\n\n[similarity]\nD = " + diagonal("1.0", "1e-5") +
         "\n\n[synthesis]\ninitial_state = " + row("-8.0", "0.0") + "\nprogress_slack = " + progress_slack + "\n";
}


}  // namespace mlsr::test
