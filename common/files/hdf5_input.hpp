// A hand-off file (POLICY.h5, VERIFY.h5) read as untrusted input: every dataset is
// checked for presence, type class, shape against the dimensions already read, and
// value range before it is used, so that a damaged or foreign file is refused with
// an Error (bad_input, exit 1) naming the file, the dataset, what it holds and what
// was expected — never an out-of-bounds read later.
//
// Shapes are given as extents: a fixed size with the symbol it stands for (e.g.
// {"n", 2}), or any() for a dimension the dataset itself establishes (the caller
// takes it from the returned shape). Value ranges are closed intervals; NaN is
// refused unless the range allows it. Readers of a format are structured one
// function per group, each taking the dimensions it depends on.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/files/hdf5_io.hpp"

namespace mlsr {

struct Extent {
  std::string symbol;     // shown in messages ("" for a literal)
  std::int64_t size = -1;  // < 0: any size
  static Extent any(std::string symbol = "") { return {std::move(symbol), -1}; }
};

struct ValueRange {
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  bool allow_nan = false;
  static ValueRange finite();       // (−∞, ∞) without ±∞ and NaN
  static ValueRange probability();  // [0, 1]
  static ValueRange nonnegative();  // [0, ∞) finite
  static ValueRange positive();     // (0, ∞) finite
  static ValueRange at_least(double minimum, bool finite = true);
  static ValueRange between(double minimum, double maximum);
  bool holds(double x) const;
  std::string describe() const;
  bool finite_only = true;  // ±∞ refused
  bool open_lower = false;  // lower itself refused
};

class Hdf5Input {
 public:
  // Opens the file and checks the root attribute `format` against `format`;
  // `what` names the kind of file in messages ("an mlsr policy file"), `hint` says how
  // to write a good one.
  Hdf5Input(const std::string& path, const std::string& format, const std::string& what, const std::string& hint);

  const std::string& path() const { return reader_.path(); }
  bool has(const std::string& name) const { return reader_.has(name); }
  const Hdf5Reader& reader() const { return reader_; }  // for groups validated by their own reader
  std::string attribute(const std::string& name) const;

  // Float datasets (any float width) of the given shape, values in range (C order).
  std::vector<double> reals(const std::string& name, const std::vector<Extent>& shape, const ValueRange& range,
                            std::vector<std::int64_t>* actual = nullptr) const;
  Eigen::MatrixXd matrix(const std::string& name, const Extent& rows, const Extent& cols,
                         const ValueRange& range = ValueRange::finite()) const;
  Eigen::VectorXd vector(const std::string& name, const Extent& size,
                         const ValueRange& range = ValueRange::finite()) const;
  double real(const std::string& name, const ValueRange& range = ValueRange::finite()) const;  // rank-0

  // Integer datasets of the given shape with values in [lower, upper].
  std::vector<std::int32_t> integers(const std::string& name, const std::vector<Extent>& shape, std::int64_t lower,
                                     std::int64_t upper, std::vector<std::int64_t>* actual = nullptr) const;
  std::vector<std::uint8_t> flags(const std::string& name, const std::vector<Extent>& shape) const;  // 0 or 1
  std::int64_t integer(const std::string& name, std::int64_t lower, std::int64_t upper) const;  // rank-0

  // A 1-D dataset of strings (fixed length as mlsr writes them, or variable length as h5py does).
  std::vector<std::string> strings(const std::string& name, const Extent& size) const;

  // Throws Error(path: name: message).
  [[noreturn]] void fail(const std::string& name, const std::string& message) const;

 private:
  Hdf5DatasetInfo expect(const std::string& name, Hdf5TypeClass type, const std::vector<Extent>& shape) const;
  Hdf5Reader reader_;
  std::string what_, hint_;
};

}  // namespace mlsr
