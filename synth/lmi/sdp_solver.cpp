// solve_sdp with CSDP (Debian libsdp). See sdp_solver.hpp for the contract.
//
// CSDP solves the pair
//   (P) max tr(C X)  s.t. tr(A_k X) = a_k, X ⪰ 0,
//   (D) min aᵀy      s.t. Σ_k y_k A_k − C = Z ⪰ 0,
// so our problem is its dual (D) with a = objective, A_k = coefficient_k and
// C = −constant. Its arrays are 1-based and must be malloc'd: free_prob frees them.
//
// CSDP's easy_sdp reads its parameters through initparams(), which in the
// library opens ./param.csdp (output would then depend on the working
// directory) and defaults to printlevel 1 (iteration logs on stdout). easy_sdp
// calls initparams through the PLT, so the definition below takes precedence
// and supplies mlsr's parameters instead; solve_sdp checks that it was used.
#include "synth/lmi/sdp_solver.hpp"

#include <cmath>
#include <cstdlib>
#include <mutex>
#include <new>

#include "common/core/error.hpp"

extern "C" {
#include <csdp/declarations.h>
}

namespace {

// Guarded by solver_mutex: the parameters for the current call and a count of
// how often CSDP asked for them.
std::mutex solver_mutex;
struct paramstruc current_parameters;
int initparams_calls = 0;

template <typename T>
T* allocate_array(std::size_t count) {
  void* memory = std::calloc(count, sizeof(T));
  if (memory == nullptr) throw std::bad_alloc();
  return static_cast<T*>(memory);
}

// The library's defaults (CSDP user guide), with our tolerances.
struct paramstruc make_parameters(const mlsr::SdpOptions& options) {
  struct paramstruc p{};
  p.axtol = options.tolerance;
  p.atytol = options.tolerance;
  p.objtol = options.tolerance;
  p.pinftol = 1.0e8;
  p.dinftol = 1.0e8;
  p.maxiter = options.max_iterations;
  p.minstepfrac = 0.90;
  p.maxstepfrac = 0.97;
  p.minstepp = 1.0e-8;
  p.minstepd = 1.0e-8;
  p.usexzgap = 1;
  p.tweakgap = 0;
  p.affine = 0;
  p.perturbobj = 1.0;
  p.fastmode = 0;
  return p;
}

}  // namespace

// Replaces the library's initparams (see the file comment). Only ever called by
// easy_sdp while solver_mutex is held.
extern "C" void initparams(struct paramstruc* params, int* pprintlevel) {
  *params = current_parameters;
  *pprintlevel = 0;
  ++initparams_calls;
}

namespace mlsr {

std::string to_string(SdpStatus status) {
  switch (status) {
    case SdpStatus::solved: return "solved";
    case SdpStatus::inaccurate: return "inaccurate";
    case SdpStatus::infeasible: return "infeasible";
    case SdpStatus::unbounded: return "unbounded";
    case SdpStatus::failed: return "failed";
  }
  return "unknown";
}

namespace {

void validate(const SdpProblem& problem) {
  if (problem.num_variables < 1) throw Error("SDP: no variables");
  if (problem.objective.size() != problem.num_variables)
    throw Error("SDP: objective has " + std::to_string(problem.objective.size()) +
                " entries, expected " + std::to_string(problem.num_variables));
  if (!problem.objective.allFinite()) throw Error("SDP: non-finite objective");
  if (problem.blocks.empty()) throw Error("SDP: no LMI blocks");
  std::vector<bool> used(static_cast<std::size_t>(problem.num_variables), false);
  for (std::size_t b = 0; b < problem.blocks.size(); ++b) {
    const LmiBlock& block = problem.blocks[b];
    const auto size = block.constant.rows();
    if (size < 1 || block.constant.cols() != size || !block.constant.allFinite())
      throw Error("SDP: block " + std::to_string(b) + " has a malformed constant term");
    for (const auto& [variable, coefficient] : block.terms) {
      if (variable < 0 || variable >= problem.num_variables)
        throw Error("SDP: block " + std::to_string(b) + " refers to variable " +
                    std::to_string(variable));
      if (coefficient.rows() != size || coefficient.cols() != size || !coefficient.allFinite())
        throw Error("SDP: block " + std::to_string(b) + " has a malformed coefficient of variable " +
                    std::to_string(variable));
      if (coefficient.cwiseAbs().maxCoeff() > 0.0) used[static_cast<std::size_t>(variable)] = true;
    }
  }
  for (int k = 0; k < problem.num_variables; ++k)
    if (!used[static_cast<std::size_t>(k)])
      throw Error("SDP: variable " + std::to_string(k) + " appears in no block");
}

SdpStatus status_of(int code) {
  switch (code) {
    case 0: return SdpStatus::solved;
    case 1: return SdpStatus::unbounded;   // (P) infeasible ⇒ our (D) unbounded
    case 2: return SdpStatus::infeasible;  // (D) infeasible
    case 3: return SdpStatus::inaccurate;
    default: return SdpStatus::failed;
  }
}

}  // namespace

namespace {

// The constraint matrices: one linked list of sparse blocks per variable (k of them), in
// increasing block order, upper-triangle entries only (CSDP's layout, 1-based).
struct constraintmatrix* constraint_lists(const SdpProblem& problem) {
  const int num_blocks = static_cast<int>(problem.blocks.size());
  const int k = problem.num_variables;
  auto* constraints = allocate_array<struct constraintmatrix>(static_cast<std::size_t>(k) + 1);
  for (int b = num_blocks; b >= 1; --b) {  // prepend, so lists end up ascending
    const LmiBlock& block = problem.blocks[static_cast<std::size_t>(b - 1)];
    const int size = static_cast<int>(block.constant.rows());
    // Several terms may name the same variable: sum them first.
    std::vector<Eigen::MatrixXd> summed(static_cast<std::size_t>(k));
    for (const auto& [variable, coefficient] : block.terms) {
      auto& target = summed[static_cast<std::size_t>(variable)];
      if (target.size() == 0) target = Eigen::MatrixXd::Zero(size, size);
      target += coefficient;
    }
    for (int variable = 0; variable < k; ++variable) {
      const Eigen::MatrixXd& coefficient = summed[static_cast<std::size_t>(variable)];
      if (coefficient.size() == 0) continue;
      int count = 0;
      for (int j = 0; j < size; ++j)
        for (int i = 0; i <= j; ++i)
          if (coefficient(i, j) != 0.0) ++count;
      if (count == 0) continue;
      auto* sparse = allocate_array<struct sparseblock>(1);
      sparse->blocknum = b;
      sparse->blocksize = size;
      sparse->constraintnum = variable + 1;
      sparse->numentries = count;
      sparse->issparse = 1;
      sparse->entries = allocate_array<double>(static_cast<std::size_t>(count) + 1);
      sparse->iindices = allocate_array<int>(static_cast<std::size_t>(count) + 1);
      sparse->jindices = allocate_array<int>(static_cast<std::size_t>(count) + 1);
      int entry = 1;
      for (int j = 0; j < size; ++j)
        for (int i = 0; i <= j; ++i)
          if (coefficient(i, j) != 0.0) {
            sparse->iindices[entry] = i + 1;
            sparse->jindices[entry] = j + 1;
            sparse->entries[entry] = coefficient(i, j);
            ++entry;
          }
      sparse->next = constraints[variable + 1].blocks;
      sparse->nextbyblock = nullptr;
      constraints[variable + 1].blocks = sparse;
    }
  }
  return constraints;
}

}  // namespace

SdpSolution solve_sdp(const SdpProblem& problem, const SdpOptions& options) {
  validate(problem);
  const int num_blocks = static_cast<int>(problem.blocks.size());
  const int k = problem.num_variables;
  int n = 0;
  for (const auto& block : problem.blocks) n += static_cast<int>(block.constant.rows());

  // C = −constant, dense per block, column-major with 1-based ijtok.
  struct blockmatrix C;
  C.nblocks = num_blocks;
  C.blocks = allocate_array<struct blockrec>(static_cast<std::size_t>(num_blocks) + 1);
  for (int b = 1; b <= num_blocks; ++b) {
    const Eigen::MatrixXd& constant = problem.blocks[static_cast<std::size_t>(b - 1)].constant;
    const int size = static_cast<int>(constant.rows());
    C.blocks[b].blockcategory = MATRIX;
    C.blocks[b].blocksize = size;
    C.blocks[b].data.mat = allocate_array<double>(static_cast<std::size_t>(size) * size);
    for (int i = 1; i <= size; ++i)
      for (int j = 1; j <= size; ++j) {
        // Symmetrise from the upper triangle, as documented.
        const double value = i <= j ? constant(i - 1, j - 1) : constant(j - 1, i - 1);
        C.blocks[b].data.mat[ijtok(i, j, size)] = -value;
      }
  }

  double* a = allocate_array<double>(static_cast<std::size_t>(k) + 1);
  for (int i = 1; i <= k; ++i) a[i] = problem.objective(i - 1);

  auto* constraints = constraint_lists(problem);

  SdpSolution solution;
  {
    std::lock_guard<std::mutex> lock(solver_mutex);
    current_parameters = make_parameters(options);
    const int calls_before = initparams_calls;
    struct blockmatrix X, Z;
    double* y = nullptr;
    double primal_objective = 0.0, dual_objective = 0.0;
    initsoln(n, k, C, a, constraints, &X, &y, &Z);
    const int code =
        easy_sdp(n, k, C, a, constraints, 0.0, &X, &y, &Z, &primal_objective, &dual_objective);
    const bool used_our_parameters = initparams_calls > calls_before;
    solution.solver_code = code;
    solution.status = status_of(code);
    solution.y.resize(k);
    bool finite = true;
    for (int i = 1; i <= k; ++i) {
      solution.y(i - 1) = y[i];
      finite = finite && std::isfinite(y[i]);
    }
    free_prob(n, k, C, a, constraints, X, y, Z);
    ensure(used_our_parameters,
           "CSDP did not take mlsr's parameters (initparams was not replaced); "
           "its output would depend on ./param.csdp");
    if (!finite) solution.status = SdpStatus::failed;
  }
  solution.objective = problem.objective.dot(solution.y);
  return solution;
}

}  // namespace mlsr
