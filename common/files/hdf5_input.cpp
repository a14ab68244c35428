#include "common/files/hdf5_input.hpp"

#include <cmath>
#include <sstream>

#include "common/core/error.hpp"

namespace mlsr {

namespace {

std::string number(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

std::string shape_text(const std::vector<std::int64_t>& shape) {
  if (shape.empty()) return "a scalar";
  std::string s = "shape (";
  for (size_t k = 0; k < shape.size(); ++k) s += (k ? ", " : "") + std::to_string(shape[k]);
  return s + ")";
}

std::string extents_text(const std::vector<Extent>& shape) {
  if (shape.empty()) return "a scalar";
  std::string symbols = "(", sizes = "(";
  bool named = false;
  for (size_t k = 0; k < shape.size(); ++k) {
    const Extent& e = shape[k];
    const std::string size = e.size < 0 ? "any" : std::to_string(e.size);
    symbols += (k ? ", " : "") + (e.symbol.empty() ? size : e.symbol);
    sizes += (k ? ", " : "") + size;
    named = named || !e.symbol.empty();
  }
  return "shape " + (named ? symbols + ") = " : std::string()) + sizes + ")";
}

const char* type_name(Hdf5TypeClass t) {
  switch (t) {
    case Hdf5TypeClass::integer: return "integer";
    case Hdf5TypeClass::floating: return "floating-point";
    case Hdf5TypeClass::string: return "string";
    default: return "non-numeric";
  }
}

}  // namespace

ValueRange ValueRange::finite() { return {}; }
ValueRange ValueRange::probability() { return between(0.0, 1.0); }
ValueRange ValueRange::nonnegative() { return at_least(0.0); }
ValueRange ValueRange::positive() {
  ValueRange r = at_least(0.0);
  r.open_lower = true;
  return r;
}
ValueRange ValueRange::at_least(double minimum, bool finite) {
  ValueRange r;
  r.lower = minimum;
  r.finite_only = finite;
  return r;
}
ValueRange ValueRange::between(double minimum, double maximum) {
  ValueRange r;
  r.lower = minimum;
  r.upper = maximum;
  return r;
}

bool ValueRange::holds(double x) const {
  if (std::isnan(x)) return allow_nan;
  if (finite_only && !std::isfinite(x)) return false;
  return (open_lower ? x > lower : x >= lower) && x <= upper;
}

std::string ValueRange::describe() const {
  std::string s = std::isinf(lower) && std::isinf(upper) ? "finite numbers"
                  : std::isinf(upper)                    ? (open_lower ? "numbers > " : "numbers ≥ ") + number(lower)
                                      : "numbers in " + std::string(open_lower ? "(" : "[") + number(lower) + ", " +
                                            number(upper) + "]";
  if (!finite_only && !std::isinf(upper)) s += " or ∞";
  if (!finite_only && std::isinf(upper)) s += " (∞ allowed)";
  if (allow_nan) s += " or NaN";
  return s;
}

Hdf5Input::Hdf5Input(const std::string& path, const std::string& format, const std::string& what,
                     const std::string& hint)
    : reader_(path), what_(what), hint_(hint) {
  if (!reader_.has_attribute("format"))
    throw Error(path + ": not " + what_ + " (no root attribute 'format'; expected '" + format + "'); " + hint_);
  const std::string found = attribute("format");
  if (found != format)
    throw Error(path + ": not " + what_ + " (root attribute 'format' is '" + found + "'; expected '" + format + "'); " +
                hint_);
}

void Hdf5Input::fail(const std::string& name, const std::string& message) const {
  throw Error(path() + ": " + name + " " + message + "; " + hint_);
}

std::string Hdf5Input::attribute(const std::string& name) const {
  if (!reader_.has_attribute(name)) fail("(root attribute '" + name + "')", "is missing; expected a string");
  return reader_.attribute(name);
}

Hdf5DatasetInfo Hdf5Input::expect(const std::string& name, Hdf5TypeClass type, const std::vector<Extent>& shape) const {
  if (!reader_.has(name)) fail(name, "is missing; expected a dataset of " + extents_text(shape));
  const Hdf5DatasetInfo info = reader_.info(name);
  if (info.type != type)
    fail(name, std::string("holds ") + type_name(info.type) + " data; expected " + type_name(type) + " data of " +
                   extents_text(shape));
  bool ok = info.shape.size() == shape.size();
  for (size_t k = 0; ok && k < shape.size(); ++k) ok = shape[k].size < 0 || info.shape[k] == shape[k].size;
  if (!ok) fail(name, "has " + shape_text(info.shape) + "; expected " + extents_text(shape));
  return info;
}

std::vector<double> Hdf5Input::reals(const std::string& name, const std::vector<Extent>& shape,
                                     const ValueRange& range, std::vector<std::int64_t>* actual) const {
  const Hdf5DatasetInfo info = expect(name, Hdf5TypeClass::floating, shape);
  std::vector<double> v = reader_.doubles(name);
  for (size_t k = 0; k < v.size(); ++k)
    if (!range.holds(v[k]))
      fail(name, "holds " + number(v[k]) + " at flat index " + std::to_string(k) + "; expected " + range.describe());
  if (actual) *actual = info.shape;
  return v;
}

Eigen::MatrixXd Hdf5Input::matrix(const std::string& name, const Extent& rows, const Extent& cols,
                                  const ValueRange& range) const {
  std::vector<std::int64_t> shape;
  const std::vector<double> v = reals(name, {rows, cols}, range, &shape);
  Eigen::MatrixXd m(shape[0], shape[1]);
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = v[static_cast<size_t>(r * m.cols() + c)];
  return m;
}

Eigen::VectorXd Hdf5Input::vector(const std::string& name, const Extent& size, const ValueRange& range) const {
  const std::vector<double> v = reals(name, {size}, range);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

double Hdf5Input::real(const std::string& name, const ValueRange& range) const {
  return reals(name, {}, range).front();
}

std::vector<std::int32_t> Hdf5Input::integers(const std::string& name, const std::vector<Extent>& shape,
                                              std::int64_t lower, std::int64_t upper,
                                              std::vector<std::int64_t>* actual) const {
  const Hdf5DatasetInfo info = expect(name, Hdf5TypeClass::integer, shape);
  // Read as 64-bit so that values beyond int32 are seen, not saturated.
  const std::vector<std::int64_t> wide = reader_.wide_ints(name);
  std::vector<std::int32_t> v(wide.size());
  for (size_t k = 0; k < wide.size(); ++k) {
    if (wide[k] < lower || wide[k] > upper)
      fail(name, "holds " + std::to_string(wide[k]) + " at flat index " + std::to_string(k) + "; expected integers in [" +
                     std::to_string(lower) + ", " + std::to_string(upper) + "]");
    v[k] = static_cast<std::int32_t>(wide[k]);
  }
  if (actual) *actual = info.shape;
  return v;
}

std::vector<std::uint8_t> Hdf5Input::flags(const std::string& name, const std::vector<Extent>& shape) const {
  const std::vector<std::int32_t> v = integers(name, shape, 0, 1);
  return {v.begin(), v.end()};
}

std::int64_t Hdf5Input::integer(const std::string& name, std::int64_t lower, std::int64_t upper) const {
  expect(name, Hdf5TypeClass::integer, {});
  const std::int64_t v = reader_.wide_ints(name).front();
  if (v < lower || v > upper)
    fail(name, "is " + std::to_string(v) + "; expected an integer in [" + std::to_string(lower) + ", " +
                   std::to_string(upper) + "]");
  return v;
}

std::vector<std::string> Hdf5Input::strings(const std::string& name, const Extent& size) const {
  expect(name, Hdf5TypeClass::string, {size});
  return reader_.strings(name);
}

}  // namespace mlsr
