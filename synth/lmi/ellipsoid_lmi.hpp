// The one builder of the λ-LMI of an invariant ellipsoid (SPEC §5, §12): the pieces that the
// grid's fixed-D pair, the grid's free D (similarity weighting matrix), the optimised gain and
// R_r (invariant_ellipsoid.hpp) assemble into their SDPs.
//
// The contraction block, for every vertex v of the disturbance set (size 2n + 1):
//   [[λ X, 0, (A X + G Y)ᵀ], [0, c − λ, vᵀ], [A X + G Y, v, X]] ⪰ μ I
// with X the ellipsoid's shape matrix (a variable, or fixed to I in normalised coordinates) and
// Y the gain's product variable (Y = K X, or the gain itself when X = I); G the gain's input
// matrix (B or Bw). Beside it: κ I − X ⪰ 0 (bounds unobserved directions) and the output block
// d I + t I − C X Cᵀ ⪰ 0 (t the squared output radius when minimised).
// Variables: X's upper triangle in the layout's order (`row_major`: (a, b ≥ a) row by row;
// `column_major`: (a ≤ b) column by column), then Y(i, l) at y_first + i·n + l.
// Nothing here is a guarantee: every point is re-checked by its caller (similarity_check.hpp).
// The blocks are built entry by entry in one fixed order, so that a caller's SDP is the same
// matrix for matrix whichever relation asks (the solver's bits depend on it).
#pragma once

#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "synth/lmi/sdp_solver.hpp"

namespace mlsr {

using LmiTerms = std::vector<std::pair<int, Eigen::MatrixXd>>;

enum class EntryOrder { row_major, column_major };

// The symmetric matrix variable X (n×n) as its upper-triangle entries, variables 0 … size − 1.
struct SymmetricVariable {
  std::vector<std::pair<Eigen::Index, Eigen::Index>> entries;
  int count() const { return static_cast<int>(entries.size()); }
};
SymmetricVariable symmetric_variable(Eigen::Index n, EntryOrder order);

// The size×size matrix with `value` at (i, j) and (j, i).
Eigen::MatrixXd symmetric_unit(Eigen::Index size, Eigen::Index i, Eigen::Index j, double value = 1.0);

// The contraction block's terms of X: λ E top left, A E and (A E)ᵀ off the diagonal, E bottom right.
void add_shape_terms(LmiTerms& terms, const SymmetricVariable& x, const Eigen::MatrixXd& A, double lambda);

// The contraction block's terms of the gain variable (i, l), i < G.cols(), l < n, numbered
// y_first + i·n + l: column i of G at rows n+1 … 2n of column l, and symmetrically.
void add_gain_terms(LmiTerms& terms, const Eigen::MatrixXd& G, Eigen::Index size, int y_first);

// One contraction block: `base` (2n+1 square) with the vertex v in row/column n, μ off the
// diagonal, the shared terms.
LmiBlock vertex_block(const Eigen::MatrixXd& base, const Eigen::VectorXd& vertex, double margin, const LmiTerms& terms);

// The base of a contraction block with X a variable: c − λ at (n, n), zero elsewhere.
Eigen::MatrixXd variable_shape_base(Eigen::Index n, double corner);

// d I − C X Cᵀ (+ t I when t_index ≥ 0) ⪰ 0.
LmiBlock output_block(const SymmetricVariable& x, const Eigen::MatrixXd& C, double diagonal, int t_index);

// κ I − X ⪰ 0.
LmiBlock bound_block(const SymmetricVariable& x, Eigen::Index n, double kappa);

// X and Y from a solver point.
Eigen::MatrixXd shape_from(const SymmetricVariable& x, Eigen::Index n, const Eigen::VectorXd& y);
Eigen::MatrixXd gain_from(Eigen::Index rows, Eigen::Index n, int y_first, const Eigen::VectorXd& y);

}  // namespace mlsr
