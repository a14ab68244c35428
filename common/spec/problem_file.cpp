// Reading and validating the TOML problem file (SPEC §10).
//
// Every error names the file, the line, the key, the offending value and what
// is accepted. Unknown keys are errors: a typo must not be silently ignored.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "common/core/error.hpp"
#include "common/spec/problem.hpp"

namespace mlsr {
namespace {

std::string describe(const toml::node& node) {
  std::ostringstream s;
  if (node.is_string()) {
    s << '"' << *node.value<std::string>() << '"';
  } else if (node.is_table()) {
    s << "a table";
  } else if (node.is_array()) {
    s << *node.as_array();
  } else {
    node.visit([&s](const auto& v) {
      if constexpr (toml::is_value<decltype(v)>) s << v;
    });
  }
  std::string text = s.str();
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}

// Reads typed values out of a parsed TOML document with error messages that
// carry file, line and dotted key.

// Why `name` cannot be used inside a file name, or "" when it can.
std::string file_name_defect(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.find('/') != std::string::npos || name.find('\\') != std::string::npos) return "contains a path separator";
  if (name.find("..") != std::string::npos) return "contains '..'";
  for (const char c : name)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return "contains a control character";
  return "";
}

// The name with control characters shown as \xNN.
std::string printable(const std::string& name) {
  std::string out;
  for (const char c : name) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", static_cast<unsigned char>(c));
      out += hex;
    } else {
      out += c;
    }
  }
  return out;
}

class Reader {
 public:
  explicit Reader(std::string path) : path_(std::move(path)) {}

  [[noreturn]] void fail(const toml::node* node, const std::string& key,
                         const std::string& message) const {
    std::ostringstream s;
    s << path_;
    if (node && node->source().begin.line > 0) s << ":" << node->source().begin.line;
    s << ": ";
    if (!key.empty()) s << "key '" << key << "': ";
    s << message;
    throw Error(s.str());
  }
  [[noreturn]] void fail_value(const toml::node& node, const std::string& key,
                               const std::string& accepted) const {
    fail(&node, key, "value " + describe(node) + " is not accepted; expected " + accepted);
  }

  void check_keys(const toml::table& table, const std::string& prefix,
                  const std::set<std::string>& allowed) const {
    for (const auto& [k, v] : table) {
      const std::string key(k.str());
      if (!allowed.count(key)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(&v, join(prefix, key), "unknown key; accepted keys here: " + list);
      }
    }
  }

  static std::string join(const std::string& prefix, const std::string& key) {
    return prefix.empty() ? key : prefix + "." + key;
  }

  const toml::table& table(const toml::node& node, const std::string& key) const {
    if (!node.is_table()) fail_value(node, key, "a table");
    return *node.as_table();
  }

  double number(const toml::node& node, const std::string& key) const {
    if (auto v = node.value_exact<double>()) {
      if (!std::isfinite(*v)) fail_value(node, key, "a finite number");
      return *v;
    }
    if (auto v = node.value_exact<int64_t>()) return static_cast<double>(*v);
    fail_value(node, key, "a number");
  }

  int64_t integer(const toml::node& node, const std::string& key, int64_t min_value) const {
    auto v = node.value_exact<int64_t>();
    if (!v) fail_value(node, key, "an integer ≥ " + std::to_string(min_value));
    if (*v < min_value) fail_value(node, key, "an integer ≥ " + std::to_string(min_value));
    return *v;
  }

  std::string string(const toml::node& node, const std::string& key) const {
    auto v = node.value_exact<std::string>();
    if (!v) fail_value(node, key, "a string");
    return *v;
  }

  Eigen::VectorXd vector(const toml::node& node, const std::string& key) const {
    const auto* array = node.as_array();
    if (!array || array->empty()) fail_value(node, key, "a non-empty array of numbers, e.g. [1.0, 2.0]");
    Eigen::VectorXd v(static_cast<Eigen::Index>(array->size()));
    for (size_t i = 0; i < array->size(); ++i) {
      const toml::node& e = *array->get(i);
      if (!e.is_number()) fail_value(node, key, "a non-empty array of numbers, e.g. [1.0, 2.0]");
      v(static_cast<Eigen::Index>(i)) = number(e, key);
    }
    return v;
  }

  std::vector<int> int_vector(const toml::node& node, const std::string& key) const {
    const auto* array = node.as_array();
    if (!array || array->empty()) fail_value(node, key, "a non-empty array of positive integers");
    std::vector<int> v;
    for (size_t i = 0; i < array->size(); ++i) {
      const toml::node& e = *array->get(i);
      auto x = e.value_exact<int64_t>();
      if (!x || *x < 1 || *x > (int64_t{1} << 30))
        fail_value(node, key, "a non-empty array of positive integers (each ≤ 2^30)");
      v.push_back(static_cast<int>(*x));
    }
    return v;
  }

  Eigen::MatrixXd matrix(const toml::node& node, const std::string& key) const {
    const char* accepted = "a matrix as a non-empty array of equally long rows of numbers, e.g. [[0.9, 0.1], [0.0, 0.8]]";
    const auto* rows = node.as_array();
    if (!rows || rows->empty()) fail_value(node, key, accepted);
    Eigen::Index cols = -1;
    std::vector<Eigen::VectorXd> data;
    for (size_t i = 0; i < rows->size(); ++i) {
      const toml::node& row = *rows->get(i);
      const auto* r = row.as_array();
      if (!r || r->empty()) fail_value(node, key, accepted);
      Eigen::VectorXd v = vector(row, key);
      if (cols >= 0 && v.size() != cols)
        fail(&node, key, "row " + std::to_string(i + 1) + " has " + std::to_string(v.size()) +
                             " entries but row 1 has " + std::to_string(cols) + "; expected " + accepted);
      cols = v.size();
      data.push_back(v);
    }
    Eigen::MatrixXd m(static_cast<Eigen::Index>(data.size()), cols);
    for (size_t i = 0; i < data.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = data[i].transpose();
    return m;
  }

  // `only_box`: the table holds nothing but lower and upper (regions, covers).
  Box box(const toml::node& node, const std::string& key, int dim, const std::string& dim_name,
          bool only_box = true) const {
    const toml::table& t = table(node, key);
    if (only_box) check_keys(t, key, {"lower", "upper"});
    if (!t.contains("lower")) fail(&node, join(key, "lower"), "missing; a box needs lower and upper");
    if (!t.contains("upper")) fail(&node, join(key, "upper"), "missing; a box needs lower and upper");
    Box b{vector(*t.get("lower"), join(key, "lower")), vector(*t.get("upper"), join(key, "upper"))};
    for (const char* side : {"lower", "upper"}) {
      const Eigen::VectorXd& v = std::string(side) == "lower" ? b.lower : b.upper;
      if (v.size() != dim)
        fail(t.get(side), join(key, side),
             "has " + std::to_string(v.size()) + " entries; expected " + std::to_string(dim) + " (" + dim_name + ")");
    }
    for (int d = 0; d < dim; ++d) {
      if (!(b.lower(d) < b.upper(d))) {
        std::ostringstream s;
        s << "lower[" << d << "] = " << b.lower(d) << " is not below upper[" << d << "] = " << b.upper(d)
          << "; expected lower < upper in every dimension";
        fail(&node, key, s.str());
      }
    }
    return b;
  }

  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string shape(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "×" + std::to_string(m.cols());
}

void require_shape(const Reader& r, const toml::node* node, const std::string& key,
                   const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const std::string& why) {
  if (m.rows() != rows || m.cols() != cols)
    r.fail(node, key, "is " + shape(m) + "; expected " + std::to_string(rows) + "×" +
                          std::to_string(cols) + " (" + why + ")");
}

const toml::node* find(const toml::table& t, const char* key) { return t.get(key); }

const toml::node& require(const Reader& r, const toml::table& t, const std::string& prefix,
                          const char* key, const std::string& what) {
  const toml::node* n = t.get(key);
  if (!n) r.fail(&t, Reader::join(prefix, key), "missing; expected " + what);
  return *n;
}

void parse_model(const Reader& r, const toml::table& root, Problem& p) {
  const toml::table& t = r.table(require(r, root, "", "model", "a [model] table with A, B, C, Bw"), "model");
  r.check_keys(t, "model", {"A", "B", "C", "Bw", "offset", "noise_mean", "noise_cov"});
  ModelSpec& m = p.model;
  m.A = r.matrix(require(r, t, "model", "A", "the n×n state matrix"), "model.A");
  const Eigen::Index n = m.A.rows();
  require_shape(r, t.get("A"), "model.A", m.A, n, n, "A must be square");
  m.B = r.matrix(require(r, t, "model", "B", "the n×m input matrix"), "model.B");
  if (m.B.rows() != n) require_shape(r, t.get("B"), "model.B", m.B, n, m.B.cols(), "B needs n rows, n from A");
  m.C = r.matrix(require(r, t, "model", "C", "the q×n output matrix"), "model.C");
  if (m.C.cols() != n) require_shape(r, t.get("C"), "model.C", m.C, m.C.rows(), n, "C needs n columns, n from A");
  m.Bw = r.matrix(require(r, t, "model", "Bw", "the n×p noise matrix"), "model.Bw");
  if (m.Bw.rows() != n) require_shape(r, t.get("Bw"), "model.Bw", m.Bw, n, m.Bw.cols(), "Bw needs n rows, n from A");
  const Eigen::Index pdim = m.Bw.cols();

  m.offset = Eigen::VectorXd::Zero(n);
  if (const auto* node = find(t, "offset")) {
    m.offset = r.vector(*node, "model.offset");
    if (m.offset.size() != n) r.fail(node, "model.offset", "has " + std::to_string(m.offset.size()) + " entries; expected " + std::to_string(n) + " (state dimension)");
  }
  m.noise_mean = Eigen::VectorXd::Zero(pdim);
  if (const auto* node = find(t, "noise_mean")) {
    m.noise_mean = r.vector(*node, "model.noise_mean");
    if (m.noise_mean.size() != pdim) r.fail(node, "model.noise_mean", "has " + std::to_string(m.noise_mean.size()) + " entries; expected " + std::to_string(pdim) + " (noise dimension, columns of Bw)");
  }
  m.noise_cov = Eigen::MatrixXd::Identity(pdim, pdim);
  if (const auto* node = find(t, "noise_cov")) {
    m.noise_cov = r.matrix(*node, "model.noise_cov");
    require_shape(r, node, "model.noise_cov", m.noise_cov, pdim, pdim, "p×p, p = columns of Bw");
    const double scale = std::max(1.0, m.noise_cov.cwiseAbs().maxCoeff());
    if ((m.noise_cov - m.noise_cov.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale)
      r.fail(node, "model.noise_cov", "is not symmetric; expected a symmetric positive definite matrix");
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m.noise_cov);
    if (eig.eigenvalues().minCoeff() <= 1e-12 * scale) {
      std::ostringstream s;
      s << "is not positive definite (smallest eigenvalue " << eig.eigenvalues().minCoeff()
        << "); expected a symmetric positive definite covariance (a variance, not a standard deviation)";
      r.fail(node, "model.noise_cov", s.str());
    }
  }
}

void parse_reduction(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "reduction");
  if (!node) return;
  const toml::table& t = r.table(*node, "reduction");
  r.check_keys(t, "reduction", {"projection", "dimension", "offset", "truncation", "interface_share", "cover_epsilon", "shape"});
  const int n = p.state_dim();
  ReductionSpec spec;
  const auto* projection = find(t, "projection");
  const auto* dimension = find(t, "dimension");
  if (projection && dimension)
    r.fail(dimension, "reduction.dimension", "given together with reduction.projection; give one of them (the projection fixes r)");
  if (!projection && !dimension)
    r.fail(node, "reduction", "needs reduction.projection (an n×r matrix P, x ≈ P x_r + c) or reduction.dimension (r, P by balanced truncation)");
  if (projection) {
    Eigen::MatrixXd P = r.matrix(*projection, "reduction.projection");
    if (P.rows() != n || P.cols() >= n)
      r.fail(projection, "reduction.projection", "is " + shape(P) + "; expected n×r with n = " + std::to_string(n) +
                                                     " (rows of model.A) and 1 ≤ r < n, one row per full state coordinate");
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(P);
    const Eigen::VectorXd sv = svd.singularValues();
    if (!(sv(sv.size() - 1) > 1e-10 * sv(0))) {
      std::ostringstream s;
      s << "does not have full column rank (smallest singular value " << sv(sv.size() - 1) << " of largest " << sv(0)
        << "); expected " << P.cols() << " linearly independent columns, e.g. unit vectors of the kept coordinates";
      r.fail(projection, "reduction.projection", s.str());
    }
    spec.projection = P;
  }
  if (dimension) {
    const int64_t d = r.integer(*dimension, "reduction.dimension", 1);
    if (d >= n) r.fail_value(*dimension, "reduction.dimension", "an integer r with 1 ≤ r < " + std::to_string(n) + " (the state dimension)");
    spec.dimension = static_cast<int>(d);
  }
  if (const auto* offset = find(t, "offset")) {
    Eigen::VectorXd c = r.vector(*offset, "reduction.offset");
    if (c.size() != n)
      r.fail(offset, "reduction.offset", "has " + std::to_string(c.size()) + " entries; expected " + std::to_string(n) + " (full state dimension)");
    spec.offset = c;
  }
  if (const auto* truncation = find(t, "truncation")) {
    spec.truncation = r.number(*truncation, "reduction.truncation");
    if (!(spec.truncation > 0.0 && spec.truncation < 0.5))
      r.fail_value(*truncation, "reduction.truncation", "a probability budget δ_r in (0, 0.5), e.g. 1e-4");
  }
  if (const auto* share = find(t, "interface_share")) {
    spec.interface_share = r.number(*share, "reduction.interface_share");
    if (!(spec.interface_share > 0.0 && spec.interface_share <= 1.0))
      r.fail_value(*share, "reduction.interface_share", "a share of the input box in (0, 1], e.g. 0.5");
  }
  if (const auto* cover = find(t, "cover_epsilon")) {
    spec.cover_epsilon = r.number(*cover, "reduction.cover_epsilon");
    if (!(*spec.cover_epsilon > 0.0))
      r.fail_value(*cover, "reduction.cover_epsilon", "a grid-layer precision ε > 0 (at least layer 1's epsilon)");
  }
  if (const auto* shape = find(t, "shape")) {
    const auto parsed = parse_relation_shape(r.string(*shape, "reduction.shape"));
    if (!parsed) r.fail_value(*shape, "reduction.shape", "\"ellipsoid\" (the default) or \"box\"");
    spec.shape = *parsed;
  }
  p.reduction = spec;
}

void parse_spaces(const Reader& r, const toml::table& root, Problem& p) {
  const int n = p.grid_dim(), mdim = p.input_dim();
  {
    const auto& node = require(r, root, "", "state_space", "a [state_space] table with lower, upper, cells");
    const toml::table& t = r.table(node, "state_space");
    r.check_keys(t, "state_space", {"lower", "upper", "cells"});
    p.state_space = r.box(node, "state_space", n,
                          p.reduction ? "reduced dimension r of [reduction]" : "state dimension n of model.A", false);
    const auto& cells = require(r, t, "state_space", "cells", "cells per dimension, e.g. [200]");
    p.cells = r.int_vector(cells, "state_space.cells");
    if (static_cast<int>(p.cells.size()) != n)
      r.fail(&cells, "state_space.cells", "has " + std::to_string(p.cells.size()) + " entries; expected " + std::to_string(n) + (p.reduction ? " (reduced dimension)" : " (state dimension)"));
  }
  {
    const auto& node = require(r, root, "", "inputs", "an [inputs] table with lower, upper, points");
    const toml::table& t = r.table(node, "inputs");
    r.check_keys(t, "inputs", {"lower", "upper", "points"});
    p.input_space = r.box(node, "inputs", mdim, "input dimension m, columns of model.B", false);
    const auto& points = require(r, t, "inputs", "points", "grid points per input dimension, e.g. [7]");
    p.input_points = r.int_vector(points, "inputs.points");
    if (static_cast<int>(p.input_points.size()) != mdim)
      r.fail(&points, "inputs.points", "has " + std::to_string(p.input_points.size()) + " entries; expected " + std::to_string(mdim) + " (input dimension)");
  }
  if (const auto* node = find(root, "abstraction")) {
    const toml::table& t = r.table(*node, "abstraction");
    r.check_keys(t, "abstraction", {"tolerance", "method", "separable_threshold", "auto_block"});
    if (const auto* tol = find(t, "tolerance")) {
      p.truncation_tolerance = r.number(*tol, "abstraction.tolerance");
      if (!(p.truncation_tolerance >= 0.0 && p.truncation_tolerance < 1e-2))
        r.fail_value(*tol, "abstraction.tolerance", "a number in [0, 0.01)");
    }
    if (const auto* method = find(t, "method")) {
      const std::string s = r.string(*method, "abstraction.method");
      static const std::map<std::string, AbstractionMethod> methods{
          {"exact", AbstractionMethod::exact}, {"separable", AbstractionMethod::separable},
          {"snapped", AbstractionMethod::snapped}, {"auto", AbstractionMethod::automatic},
          {"block", AbstractionMethod::block}};
      auto it = methods.find(s);
      if (it == methods.end())
        r.fail_value(*method, "abstraction.method", "one of \"exact\", \"separable\", \"snapped\", \"block\", \"auto\"");
      p.abstraction_method = it->second;
    }
    if (const auto* threshold = find(t, "separable_threshold")) {
      const std::string s = r.string(*threshold, "abstraction.separable_threshold");
      if (s != "scaled" && s != "tolerance")
        r.fail_value(*threshold, "abstraction.separable_threshold", "\"scaled\" or \"tolerance\"");
      p.separable_threshold = s == "scaled" ? SeparableThreshold::scaled : SeparableThreshold::tolerance;
    }
    if (const auto* allow = find(t, "auto_block")) {
      const auto v = allow->value_exact<bool>();
      if (!v) r.fail_value(*allow, "abstraction.auto_block", "true or false (false: auto never picks \"block\")");
      p.auto_block = *v;
    }
  }
}

bool is_identifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

void parse_spec(const Reader& r, const toml::table& root, Problem& p) {
  const auto& node = require(r, root, "", "spec", "a [spec] table with formula and regions");
  const toml::table& t = r.table(node, "spec");
  r.check_keys(t, "spec", {"formula", "regions"});
  p.formula = r.string(require(r, t, "spec", "formula", "an scLTL formula string, e.g. \"!p2 U p1\""), "spec.formula");
  if (const auto* regions = find(t, "regions")) {
    const toml::table& rt = r.table(*regions, "spec.regions");
    for (const auto& [k, v] : rt) {
      const std::string name(k.str());
      const std::string key = "spec.regions." + name;
      if (!is_identifier(name) || name == "true" || name == "false" || name == "X" || name == "F" ||
          name == "U" || name == "G" || name == "R" || name == "W")
        r.fail(&v, key, "region name '" + name + "' is not an atom; expected an identifier [A-Za-z_][A-Za-z0-9_]* other than true, false and the operators X F U G R W");
      p.regions.push_back({name, r.box(v, key, p.output_dim(), "output dimension q, rows of model.C")});
    }
  }
  std::sort(p.regions.begin(), p.regions.end(), [](const Region& a, const Region& b) { return a.name < b.name; });
  if (p.regions.size() > 16)
    r.fail(&node, "spec.regions", std::to_string(p.regions.size()) + " regions; at most 16 atoms are accepted");
}

// [layers_auto] (SPEC §13), the alternative to [[layers]]. Keys: count (1..4 or
// "auto"), objective ("initial_state" or "mean"), budget_seconds (> 0). Layer
// numbers do not exist yet, so everything that names them is refused with it.
void parse_layers_auto(const Reader& r, const toml::table& root, Problem& p) {
  const toml::node& node = *root.get("layers_auto");
  if (root.contains("layers"))
    r.fail(root.get("layers"), "layers",
           "[[layers]] given together with [layers_auto]; expected exactly one of them (explicit layers, or "
           "layers chosen by the search)");
  const toml::table& t = r.table(node, "layers_auto");
  r.check_keys(t, "layers_auto", {"count", "objective", "budget_seconds"});
  LayersAuto a;
  const std::string count_accepted = "an integer 1.." + std::to_string(LayersAuto::max_auto_layers) + " or \"auto\"";
  if (const auto* c = find(t, "count")) {
    if (c->is_string()) {
      if (r.string(*c, "layers_auto.count") != "auto") r.fail_value(*c, "layers_auto.count", count_accepted);
      a.count = 0;
    } else {
      const auto v = c->value_exact<int64_t>();
      if (!v || *v < 1 || *v > LayersAuto::max_auto_layers) r.fail_value(*c, "layers_auto.count", count_accepted);
      a.count = static_cast<int>(*v);
    }
  }
  if (const auto* o = find(t, "objective")) {
    const std::string s = r.string(*o, "layers_auto.objective");
    if (s == "initial_state") a.objective = LayerObjective::initial_state;
    else if (s == "mean") a.objective = LayerObjective::mean;
    else r.fail_value(*o, "layers_auto.objective", "\"initial_state\" (the bound at synthesis.initial_state) or \"mean\" (the mean bound over the cell centres)");
  }
  if (const auto* b = find(t, "budget_seconds")) {
    a.budget_seconds = r.number(*b, "layers_auto.budget_seconds");
    if (!(a.budget_seconds > 0.0)) r.fail_value(*b, "layers_auto.budget_seconds", "a number of seconds > 0");
  }
  p.layers_auto = a;
}

// Tables that name layer numbers, which [layers_auto] has not chosen yet
// (checked before those tables are read, so that the error names the cause).
void refuse_layer_numbers(const Reader& r, const toml::table& root) {
  if (const auto* s = root.get("similarity"); s && s->is_table() && s->as_table()->contains("delta"))
    r.fail(s->as_table()->get("delta"), "similarity.delta",
           "overrides δ per layer pair, which [layers_auto] has not chosen yet; expected no delta with [layers_auto]");
  if (const auto* s = root.get("switching"); s && s->is_table() && !s->as_table()->empty())
    r.fail(s, "switching",
           "names layer numbers (rules, mode), which [layers_auto] has not chosen yet; expected no [switching] "
           "table with [layers_auto] (switching is optimised)");
}

// The objective's own requirement, checked after [synthesis] is read.
void check_layers_auto_objective(const Reader& r, const toml::table& root, const Problem& p) {
  if (!p.layers_auto || p.layers_auto->objective != LayerObjective::initial_state || p.initial_state) return;
  const toml::table& t = *root.get("layers_auto")->as_table();
  r.fail(t.contains("objective") ? t.get("objective") : root.get("layers_auto"), "layers_auto.objective",
         "is \"initial_state\"" + std::string(t.contains("objective") ? "" : " (the default)") +
             " but [synthesis] has no initial_state; expected synthesis.initial_state = [...] or objective = \"mean\"");
}

void parse_layers(const Reader& r, const toml::table& root, Problem& p) {
  if (root.contains("layers_auto")) {
    parse_layers_auto(r, root, p);
    refuse_layer_numbers(r, root);
    return;
  }
  const auto& node = require(r, root, "", "layers", "one or more [[layers]] tables with epsilon, or [layers_auto]");
  const auto* array = node.as_array();
  if (!array || array->empty() || !array->is_array_of_tables())
    r.fail_value(node, "layers", "an array of tables [[layers]], each with epsilon");
  for (size_t i = 0; i < array->size(); ++i) {
    const std::string key = "layers[" + std::to_string(i + 1) + "]";
    const toml::table& t = *array->get(i)->as_table();
    r.check_keys(t, key, {"epsilon", "cover", "dfa_states"});
    LayerSpec layer;
    const auto& eps = require(r, t, key, "epsilon", "the precision ε > 0");
    layer.epsilon = r.number(eps, key + ".epsilon");
    if (!(layer.epsilon > 0.0)) r.fail_value(eps, key + ".epsilon", "a number > 0");
    if (i > 0 && !(layer.epsilon < p.layers.back().epsilon)) {
      std::ostringstream s;
      s << "ε = " << layer.epsilon << " is not below layer " << i << "'s ε = " << p.layers.back().epsilon
        << "; expected ε strictly decreasing over the layers";
      r.fail(&eps, key + ".epsilon", s.str());
    }
    if (const auto* cover = find(t, "cover")) layer.cover = r.box(*cover, key + ".cover", p.grid_dim(), "dimension of the grid's state");
    if (const auto* states = find(t, "dfa_states")) {
      const std::string s = r.string(*states, key + ".dfa_states");
      if (s == "all") layer.dfa_states = LayerDfaStates::all;
      else if (s == "self-loop") layer.dfa_states = LayerDfaStates::self_loop;
      else r.fail_value(*states, key + ".dfa_states", "\"all\" or \"self-loop\"");
    }
    p.layers.push_back(layer);
  }
}

// "auto" (SPEC §16) is chosen from the quantified layers before any DP: it needs [[layers]] and
// is not (yet) offered with a [reduction] (R_r is quantified with the grid layers' set).
void check_relation_auto(const Reader& r, const toml::node* node, const std::string& key, const Problem& p) {
  if (p.reduction)
    r.fail(node, key, "is \"auto\" with [reduction]; expected an explicit value there (the automatic choice is for "
                      "problems without a reduction)");
  if (p.layers_auto)
    r.fail(node, key, "is \"auto\" with [layers_auto]; expected an explicit value with [layers_auto] (`mlsr tune` "
                      "searches the relation too), or [[layers]] with \"auto\"");
}

// shape and box (SPEC §15); the box's output condition Σ_l |C_kl| w_l ≤ 1 is the relation's
// (common/spec/relation.hpp).
void parse_similarity_shape(const Reader& r, const toml::table& t, Problem& p) {
  const Eigen::Index n = p.grid_dim();
  if (const auto* node = find(t, "shape")) {
    const std::string name = r.string(*node, "similarity.shape");
    const auto shape = parse_relation_shape(name);
    if (name == "auto") {
      p.similarity_shape_auto = true;
      check_relation_auto(r, node, "similarity.shape", p);
      for (const char* fixed : {"D", "box"})
        if (const auto* given = find(t, fixed))
          r.fail(given, std::string("similarity.") + fixed,
                 std::string("is given with shape = \"auto\"; ") + fixed + " fixes the shape (" +
                     (fixed[0] == 'D' ? "an ellipsoid" : "a box") + "); expected shape = \"" +
                     (fixed[0] == 'D' ? "ellipsoid" : "box") + "\" with it, or no " + fixed + " with \"auto\"");
      return;
    }
    if (!shape) r.fail_value(*node, "similarity.shape", "\"ellipsoid\" (the default), \"box\" or \"auto\" (chosen by mlsr)");
    p.similarity_shape = *shape;
  }
  const bool box = p.similarity_shape == RelationShape::box;
  if (box && find(t, "D"))
    r.fail(find(t, "D"), "similarity.D", "is given with shape = \"box\"; D weighs an ellipsoid; expected box = [w...] "
                                         "(or no D) with shape = \"box\"");
  if (const auto* node = find(t, "box")) {
    if (!box)
      r.fail(node, "similarity.box", "is given without shape = \"box\"; expected shape = \"box\" with box = [w...]");
    const Eigen::VectorXd w = r.vector(*node, "similarity.box");
    if (w.size() != n)
      r.fail(node, "similarity.box", "has " + std::to_string(w.size()) + " entries; expected " + std::to_string(n) +
                                         " (one half-width per state dimension)");
    if (!(w.array() > 0.0).all())
      r.fail(node, "similarity.box", "has an entry ≤ 0; expected half-widths w_k > 0");
    // With a reduction, w weighs x_r and the condition is checked on C_r once P is known
    // (box_widths, synth/relation/similarity_box.cpp), as for D.
    const double ratio = p.reduction ? 0.0 : output_condition_ratio(p.model.C, ErrorSet::box_set(w));
    if (!satisfies_output_condition(ratio)) {
      std::ostringstream s;
      s << "violates Σ_l |C_kl| w_l ≤ 1 (the largest row sum is " << ratio
        << "); expected a box with ‖C e‖_∞ ≤ 1 on it, e.g. this box divided by " << ratio;
      r.fail(node, "similarity.box", s.str());
    }
    p.similarity_box = w;
  }
}

void parse_similarity(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "similarity");
  if (!node) return;
  const toml::table& t = r.table(*node, "similarity");
  r.check_keys(t, "similarity", {"D", "delta", "lambda_grid", "shape", "box"});
  const Eigen::Index n = p.grid_dim(), L = p.num_layers();
  parse_similarity_shape(r, t, p);
  if (const auto* d = find(t, "D")) {
    Eigen::MatrixXd D = r.matrix(*d, "similarity.D");
    require_shape(r, d, "similarity.D", D, n, n, "n×n, n = state dimension");
    if ((D - D.transpose()).cwiseAbs().maxCoeff() > 1e-12 * std::max(1.0, D.cwiseAbs().maxCoeff()))
      r.fail(d, "similarity.D", "is not symmetric; expected a symmetric positive definite matrix with CᵀC ⪯ D");
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(D);
    if (eig.eigenvalues().minCoeff() <= 0.0)
      r.fail(d, "similarity.D", "is not positive definite; expected a symmetric positive definite matrix with CᵀC ⪯ D");
    // With a reduction, D weighs x_r and C'C ⪯ D is checked on C_r once P is known.
    const Eigen::MatrixXd C = p.reduction ? Eigen::MatrixXd::Zero(1, n) : p.model.C;
    const double ratio = output_condition_ratio(C, D);
    if (!satisfies_output_condition(ratio)) {
      std::ostringstream s;
      s << "violates CᵀC ⪯ D (the largest eigenvalue of (CᵀC, D) is " << ratio
        << "); expected D with D − CᵀC positive semidefinite, so that ‖y − ŷ‖ ≤ ‖x − x̂‖_D (scale D up by that factor)";
      r.fail(d, "similarity.D", s.str());
    }
    p.D = D;
  }
  if (const auto* d = find(t, "delta")) {
    Eigen::MatrixXd delta = r.matrix(*d, "similarity.delta");
    require_shape(r, d, "similarity.delta", delta, L, L, "L×L, L = number of layers");
    if ((delta.array() < 0.0).any() || (delta.array() > 1.0).any())
      r.fail(d, "similarity.delta", "has an entry outside [0, 1]; expected every δ_ij in [0, 1]");
    p.delta_override = delta;
  }
  if (const auto* g = find(t, "lambda_grid"))
    p.lambda_grid = static_cast<int>(std::min<int64_t>(r.integer(*g, "similarity.lambda_grid", 1), 100000));
}

// [interface] (SPEC §15): feedback, K, margin; Û's box becomes U shrunk by the margin.
void parse_interface(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "interface");
  if (!node) return;
  const toml::table& t = r.table(*node, "interface");
  r.check_keys(t, "interface", {"feedback", "K", "margin"});
  InterfaceSpec& in = p.interface;
  const auto* feedback = find(t, "feedback");
  if (feedback) {
    const std::string f = r.string(*feedback, "interface.feedback");
    if (f == "none") in.feedback = FeedbackMode::none;
    else if (f == "optimised") in.feedback = FeedbackMode::optimised;
    else if (f == "given") in.feedback = FeedbackMode::given;
    else if (f == "auto") {
      in.feedback_auto = true;
      check_relation_auto(r, feedback, "interface.feedback", p);
    } else
      r.fail_value(*feedback, "interface.feedback",
                   "\"none\" (the default), \"optimised\", \"given\" or \"auto\" (chosen by mlsr)");
  }
  const Eigen::Index m = p.input_dim(), n = p.grid_dim();
  if (const auto* k = find(t, "K")) {
    if (in.feedback != FeedbackMode::given)
      r.fail(k, "interface.K", "is given without feedback = \"given\"; expected feedback = \"given\" with K, or no K");
    Eigen::MatrixXd K = r.matrix(*k, "interface.K");
    require_shape(r, k, "interface.K", K, m, n, "m×n, m = inputs, n = state dimension");
    in.K = K;
  } else if (in.feedback == FeedbackMode::given) {
    r.fail(feedback, "interface.feedback", "is \"given\" without K; expected K = [[...]] (m×n) with feedback = \"given\"");
  }
  const auto* margin = find(t, "margin");
  if (in.feedback_auto && !margin) return;  // the choice tries its own margins
  if (in.feedback == FeedbackMode::none && !in.feedback_auto) {
    if (margin) r.fail(margin, "interface.margin", "is given without feedback; expected feedback = \"optimised\" or \"given\" with it");
    return;
  }
  if (!margin)
    r.fail(feedback, "interface.feedback", "needs interface.margin = [...] (the reserve per input axis); expected margin");
  in.margin = r.vector(*margin, "interface.margin");
  if (in.margin.size() != m)
    r.fail(margin, "interface.margin", "has " + std::to_string(in.margin.size()) + " entries; expected " + std::to_string(m) +
                                           " (one per input axis)");
  in.actuator = p.input_space;
  for (Eigen::Index a = 0; a < m; ++a) {
    const double half = 0.5 * (p.input_space.upper(a) - p.input_space.lower(a));
    if (!(in.margin(a) > 0.0) || !(in.margin(a) < half)) {
      std::ostringstream s;
      s << "entry " << a + 1 << " is " << in.margin(a) << "; expected 0 < margin < " << half
        << " (half the input range of [inputs] on that axis, so that Û = [lower + margin, upper − margin] is not empty)";
      r.fail(margin, "interface.margin", s.str());
    }
  }
  // With [reduction] U stays whole here: R_r is quantified over u_r ∈ U, and the synthesis
  // places Û in U_r (U shrunk by the reduction's interface) shrunk by the margin (grid_input_box).
  // With "auto" U stays whole until the choice (feedback none keeps it).
  if (p.reduction || in.feedback_auto) return;
  p.input_space.lower = in.actuator.lower + in.margin;
  p.input_space.upper = in.actuator.upper - in.margin;
}

void parse_switching(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "switching");
  if (!node) return;
  const toml::table& t = r.table(*node, "switching");
  r.check_keys(t, "switching", {"mode", "rules"});
  if (const auto* mode = find(t, "mode")) {
    const std::string s = r.string(*mode, "switching.mode");
    if (s == "optimal") p.switching_mode = SwitchingMode::optimal;
    else if (s == "fixed") p.switching_mode = SwitchingMode::fixed;
    else r.fail_value(*mode, "switching.mode", "\"optimal\" or \"fixed\"");
  }
  if (const auto* rules = find(t, "rules")) {
    const auto* array = rules->as_array();
    if (!array || !array->is_array_of_tables())
      r.fail_value(*rules, "switching.rules", "an array of tables [[switching.rules]] with from, to, region");
    const int L = p.num_layers();
    for (size_t i = 0; i < array->size(); ++i) {
      const std::string key = "switching.rules[" + std::to_string(i + 1) + "]";
      const toml::table& rt = *array->get(i)->as_table();
      r.check_keys(rt, key, {"from", "to", "region"});
      SwitchingRule rule;
      for (const char* side : {"from", "to"}) {
        const auto& v = require(r, rt, key, side, "a layer number 1.." + std::to_string(L));
        const int64_t layer = r.integer(v, key + "." + side, 1);
        if (layer > L)
          r.fail_value(v, key + "." + side, "a layer number 1.." + std::to_string(L) + " (the problem has " + std::to_string(L) + " layers)");
        (std::string(side) == "from" ? rule.from : rule.to) = static_cast<int>(layer - 1);
      }
      if (const auto* region = find(rt, "region")) rule.region = r.box(*region, key + ".region", p.grid_dim(), "dimension of the grid's state");
      p.switching_rules.push_back(rule);
    }
  }
  if (p.switching_mode == SwitchingMode::fixed && p.switching_rules.empty())
    r.fail(node, "switching.rules", "missing; mode = \"fixed\" needs at least one [[switching.rules]]");
  if (p.switching_mode == SwitchingMode::optimal && !p.switching_rules.empty())
    r.fail(node, "switching.rules", "given with mode = \"optimal\"; rules are only used with mode = \"fixed\"");
}

void parse_synthesis(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "synthesis");
  if (!node) return;
  const toml::table& t = r.table(*node, "synthesis");
  r.check_keys(t, "synthesis", {"tolerance", "max_iterations", "initial_state", "threshold", "sweep", "progress_slack"});
  if (const auto* v = find(t, "progress_slack")) {  // docs/solver.md, "Steps to acceptance"
    p.progress_slack = r.number(*v, "synthesis.progress_slack");
    if (!(p.progress_slack >= 0.0 && p.progress_slack < 1.0))
      r.fail_value(*v, "synthesis.progress_slack", "a number in [0, 1) (0: no progress optimisation)");
  }
  if (const auto* v = find(t, "sweep")) {
    const std::string sweep = r.string(*v, "synthesis.sweep");
    if (sweep != "jacobi" && sweep != "gauss-seidel")
      r.fail_value(*v, "synthesis.sweep", "\"jacobi\" or \"gauss-seidel\"");
    p.gauss_seidel = sweep == "gauss-seidel";
  }
  if (const auto* v = find(t, "tolerance")) {
    p.synthesis_tolerance = r.number(*v, "synthesis.tolerance");
    if (!(p.synthesis_tolerance > 0.0 && p.synthesis_tolerance < 1.0)) r.fail_value(*v, "synthesis.tolerance", "a number in (0, 1)");
  }
  if (const auto* v = find(t, "max_iterations")) p.max_iterations = r.integer(*v, "synthesis.max_iterations", 1);
  if (const auto* v = find(t, "initial_state")) {
    p.initial_state = r.vector(*v, "synthesis.initial_state");
    if (p.initial_state->size() != p.state_dim())
      r.fail(v, "synthesis.initial_state", "has " + std::to_string(p.initial_state->size()) + " entries; expected " + std::to_string(p.state_dim()) + " (state dimension)");
  }
  if (const auto* v = find(t, "threshold")) {
    p.threshold = r.number(*v, "synthesis.threshold");
    if (!(*p.threshold >= 0.0 && *p.threshold <= 1.0)) r.fail_value(*v, "synthesis.threshold", "a probability in [0, 1]");
  }
}

void parse_verify(const Reader& r, const toml::table& root, Problem& p) {
  const auto* node = find(root, "verify");
  if (!node) return;
  const toml::table& t = r.table(*node, "verify");
  r.check_keys(t, "verify", {"samples", "horizon", "seed", "confidence", "initial_states", "horizon_bound"});
  VerifySettings& v = p.verify;
  if (const auto* x = find(t, "samples")) v.samples = r.integer(*x, "verify.samples", 1);
  if (const auto* x = find(t, "horizon")) v.horizon = r.integer(*x, "verify.horizon", 1);
  if (const auto* x = find(t, "horizon_bound")) {
    if (!x->is_boolean()) r.fail_value(*x, "verify.horizon_bound", "true or false");
    v.horizon_bound = x->value<bool>().value_or(true);
  }
  if (const auto* x = find(t, "seed")) v.seed = static_cast<uint64_t>(r.integer(*x, "verify.seed", 0));
  if (const auto* x = find(t, "confidence")) {
    v.confidence = r.number(*x, "verify.confidence");
    if (!(v.confidence > 0.0 && v.confidence < 1.0)) r.fail_value(*x, "verify.confidence", "a number in (0, 1), e.g. 0.99");
  }
  if (const auto* x = find(t, "initial_states")) {
    if (x->is_string()) {
      if (r.string(*x, "verify.initial_states") != "cells")
        r.fail_value(*x, "verify.initial_states", "\"cells\" or a list of points [[x1], [x2], ...]");
    } else {
      Eigen::MatrixXd points = r.matrix(*x, "verify.initial_states");
      if (points.cols() != p.state_dim())
        r.fail(x, "verify.initial_states", "points have " + std::to_string(points.cols()) + " entries; expected " + std::to_string(p.state_dim()) + " (state dimension)");
      for (Eigen::Index i = 0; i < points.rows(); ++i) v.initial_states.push_back(points.row(i).transpose());
    }
  }
}

}  // namespace

std::vector<std::string> Problem::atom_names() const {
  std::vector<std::string> names;
  for (const auto& r : regions) names.push_back(r.name);
  return names;
}

Problem parse_problem(const std::string& text, const std::string& source_path) {
  toml::table root;
  try {
    root = toml::parse(text, source_path);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << source_path << ":" << e.source().begin.line << ":" << e.source().begin.column
      << ": not valid TOML: " << e.description();
    throw Error(s.str());
  }
  Reader r(source_path);
  r.check_keys(root, "", {"name", "model", "reduction", "state_space", "inputs", "abstraction", "spec", "layers", "layers_auto",
                          "similarity", "interface", "switching", "synthesis", "verify"});
  Problem p;
  p.source_path = source_path;
  p.source_text = text;
  const auto* name = root.get("name");
  p.name = name ? r.string(*name, "name") : std::filesystem::path(source_path).stem().string();
  // The name becomes part of file names (`mlsr run` writes DIR/<name>.policy.h5).
  if (const std::string why = file_name_defect(p.name); !why.empty())
    r.fail(name, "name", "value '" + printable(p.name) + "'" + (name ? "" : " (from the file name)") + " " + why +
                             "; expected a non-empty name without '/', '\\', '..' or control characters");
  parse_model(r, root, p);
  parse_reduction(r, root, p);
  parse_spaces(r, root, p);
  parse_spec(r, root, p);
  parse_layers(r, root, p);
  parse_similarity(r, root, p);
  parse_interface(r, root, p);
  parse_switching(r, root, p);
  parse_synthesis(r, root, p);
  parse_verify(r, root, p);
  check_layers_auto_objective(r, root, p);
  return p;
}

Problem load_problem(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot read problem file '" + path + "': no such file or not readable");
  std::stringstream s;
  s << f.rdbuf();
  return parse_problem(s.str(), path);
}

}  // namespace mlsr
