// The λ-LMI's pieces. See ellipsoid_lmi.hpp.
#include "synth/lmi/ellipsoid_lmi.hpp"

namespace mlsr {

SymmetricVariable symmetric_variable(Eigen::Index n, EntryOrder order) {
  SymmetricVariable x;
  if (order == EntryOrder::row_major) {
    for (Eigen::Index a = 0; a < n; ++a)
      for (Eigen::Index b = a; b < n; ++b) x.entries.emplace_back(a, b);
  } else {
    for (Eigen::Index b = 0; b < n; ++b)
      for (Eigen::Index a = 0; a <= b; ++a) x.entries.emplace_back(a, b);
  }
  return x;
}

Eigen::MatrixXd symmetric_unit(Eigen::Index size, Eigen::Index i, Eigen::Index j, double value) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(size, size);
  m(i, j) = value;
  m(j, i) = value;
  return m;
}

void add_shape_terms(LmiTerms& terms, const SymmetricVariable& x, const Eigen::MatrixXd& A, double lambda) {
  const Eigen::Index n = A.rows(), size = 2 * n + 1;
  for (int k = 0; k < x.count(); ++k) {
    const Eigen::MatrixXd E = symmetric_unit(n, x.entries[k].first, x.entries[k].second);
    Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
    term.topLeftCorner(n, n) = lambda * E;
    const Eigen::MatrixXd AE = A * E;
    term.bottomLeftCorner(n, n) = AE;
    term.topRightCorner(n, n) = AE.transpose();
    term.bottomRightCorner(n, n) = E;
    terms.emplace_back(k, std::move(term));
  }
}

void add_gain_terms(LmiTerms& terms, const Eigen::MatrixXd& G, Eigen::Index size, int y_first) {
  const Eigen::Index n = G.rows(), p = G.cols();
  for (Eigen::Index i = 0; i < p; ++i)
    for (Eigen::Index l = 0; l < n; ++l) {
      // (G Y) has column l equal to G(:, i) Y(i, l).
      Eigen::MatrixXd term = Eigen::MatrixXd::Zero(size, size);
      for (Eigen::Index k = 0; k < n; ++k) {
        term(n + 1 + k, l) = G(k, i);
        term(l, n + 1 + k) = G(k, i);
      }
      terms.emplace_back(y_first + static_cast<int>(i * n + l), std::move(term));
    }
}

Eigen::MatrixXd variable_shape_base(Eigen::Index n, double corner) {
  Eigen::MatrixXd base = Eigen::MatrixXd::Zero(2 * n + 1, 2 * n + 1);
  base(n, n) = corner;
  return base;
}

LmiBlock vertex_block(const Eigen::MatrixXd& base, const Eigen::VectorXd& vertex, double margin, const LmiTerms& terms) {
  const Eigen::Index n = vertex.size();
  LmiBlock block;
  block.constant = base;
  block.constant.block(n + 1, n, n, 1) = vertex;
  block.constant.block(n, n + 1, 1, n) = vertex.transpose();
  block.constant.diagonal().array() -= margin;
  block.terms = terms;
  return block;
}

LmiBlock output_block(const SymmetricVariable& x, const Eigen::MatrixXd& C, double diagonal, int t_index) {
  const Eigen::Index n = C.cols(), q = C.rows();
  LmiBlock block;
  block.constant = diagonal * Eigen::MatrixXd::Identity(q, q);
  for (int k = 0; k < x.count(); ++k)
    block.terms.emplace_back(k, -C * symmetric_unit(n, x.entries[k].first, x.entries[k].second) * C.transpose());
  if (t_index >= 0) block.terms.emplace_back(t_index, Eigen::MatrixXd::Identity(q, q));
  return block;
}

LmiBlock bound_block(const SymmetricVariable& x, Eigen::Index n, double kappa) {
  LmiBlock block;
  block.constant = kappa * Eigen::MatrixXd::Identity(n, n);
  for (int k = 0; k < x.count(); ++k)
    block.terms.emplace_back(k, -symmetric_unit(n, x.entries[k].first, x.entries[k].second));
  return block;
}

Eigen::MatrixXd shape_from(const SymmetricVariable& x, Eigen::Index n, const Eigen::VectorXd& y) {
  Eigen::MatrixXd X(n, n);
  for (int k = 0; k < x.count(); ++k) {
    X(x.entries[k].first, x.entries[k].second) = y(k);
    X(x.entries[k].second, x.entries[k].first) = y(k);
  }
  return X;
}

Eigen::MatrixXd gain_from(Eigen::Index rows, Eigen::Index n, int y_first, const Eigen::VectorXd& y) {
  Eigen::MatrixXd Y(rows, n);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index l = 0; l < n; ++l) Y(i, l) = y(y_first + static_cast<int>(i * n + l));
  return Y;
}

}  // namespace mlsr
