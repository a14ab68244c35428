// Restarted GMRES for a fixed-point system x = A x + b (the linear evaluation of one
// policy in the DP solver, docs/solver.md). It only proposes a candidate: the solver
// certifies (or refuses) whatever comes out by a checked sweep, so nothing here carries
// a soundness claim.
//
// The operator and every reduction come from the caller, who forms sums reproducibly
// (the same bits for every thread and process count); every decision here (stopping,
// the Arnoldi coefficients) is taken from those numbers, and the element-wise updates do
// not depend on the thread count either. Vectors are the caller's layout of n doubles.
// Memory: restart + 1 basis vectors and one more, allocated on the first solve of a size
// and reused after that (no allocation per product).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

namespace mlsr {

struct GmresOperator {
  // y = A v (v and y of size n; y is overwritten).
  std::function<void(const std::vector<double>& v, std::vector<double>& y)> apply;
  // r = A x + b − x, the fixed-point residual at x.
  std::function<void(const std::vector<double>& x, std::vector<double>& r)> residual;
  // out[i] = ⟨*vectors[i], v⟩ for i < count, summed reproducibly.
  std::function<void(const std::vector<double>* const* vectors, int count, const std::vector<double>& v, double* out)>
      dots;
  // max_k |v_k| over the whole vector (every process's part).
  std::function<double(const std::vector<double>& v)> sup_norm;
  std::int64_t min_parallel = 512;  // element-wise loops run threaded from this size on
  int threads = 1;                  // ... with this many threads (num_threads: the caller's count)
};

struct GmresSettings {
  int restart = 20;                // Arnoldi vectors per cycle
  std::int64_t max_products = 64;  // calls of apply and residual together
  double target = 1e-10;           // stop once max |residual| ≤ target (checked explicitly)
};

struct GmresResult {
  std::int64_t products = 0;  // calls of apply and residual
  bool converged = false;     // an explicit residual had max |r| ≤ target
  double residual = 0.0;      // max |r| of the last explicit residual
};

class Gmres {
 public:
  // Improves x in place (x is the start).
  GmresResult solve(const GmresOperator& op, const GmresSettings& settings, std::vector<double>& x);

 private:
  std::vector<std::vector<double>> basis_;
  std::vector<double> w_;
  std::vector<double> hessenberg_, cosines_, sines_, g_, y_, h_, h2_;
  std::vector<const std::vector<double>*> pointers_;
};

}  // namespace mlsr
