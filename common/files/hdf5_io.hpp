// Small typed layer over the HDF5 C++ API for mlsr's self-describing files.
//
// Arrays are written in C order (row-major) so that h5py and MATLAB read
// them as shown in docs/policy-format.md: an Eigen matrix r × c becomes a
// dataset of shape (r, c). Paths like "/grid/centers" create their groups.
// Every HDF5 failure becomes an mlsr::Error naming the file and the object.
// AtomicFile writes to a temporary name in the same directory and renames on
// commit(), so a crash or an exception never leaves a half-written file.
//
// Hdf5Writer builds the file in memory (HDF5's core driver, no backing store) and writes
// its bytes out itself in close(): HDF5 1.10 crashes when one of its own writes fails
// (SIGSEGV in H5F__close after a failed H5Dclose, e.g. at a file-size limit or a full
// disk), so the library never writes to the disk; a failed write is mlsr's, reported with
// the system's reason (errno). The file's bytes are held in memory once, until close().
//
// Damage (docs/policy-format.md, "Damaged files"): the writer uses HDF5's 1.10 file
// format (checksums on every metadata block), fixed-length strings (no global heap),
// Fletcher-32 on every chunked dataset (scalars and empty datasets are compact: their
// data lie in the checksummed object header), and seals the closed file: the first
// hdf5_seal_bytes bytes are the HDF5 user block, holding a text line with the SHA-256
// of the bytes after it and the file's length. The reader checks the seal before the
// HDF5 library parses anything, so a file changed after writing (overwritten,
// truncated, appended bytes) is refused with an Error naming the file and "damaged",
// never handed to the library. A file that starts with the HDF5 signature has no seal
// (older mlsr, h5py): it is read without the check.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/files/hdf5_seal.hpp"

namespace H5 {
class H5File;
}

namespace mlsr {

class Hdf5Writer {
 public:
  explicit Hdf5Writer(const std::string& path);  // creates (truncates) the file
  ~Hdf5Writer();
  Hdf5Writer(const Hdf5Writer&) = delete;
  Hdf5Writer& operator=(const Hdf5Writer&) = delete;
  void matrix(const std::string& name, const Eigen::MatrixXd& m);
  void vector(const std::string& name, const Eigen::VectorXd& v);
  // An N-d array with the given shape (C order) from flat data.
  void array(const std::string& name, const std::vector<double>& data, const std::vector<std::int64_t>& shape);
  void array(const std::string& name, const std::vector<std::int32_t>& data, const std::vector<std::int64_t>& shape);
  void array(const std::string& name, const std::vector<std::uint8_t>& data, const std::vector<std::int64_t>& shape);
  void strings(const std::string& name, const std::vector<std::string>& values);
  void scalar(const std::string& name, double value);
  void scalar(const std::string& name, std::int64_t value);
  // Attributes on the root group (fixed-length UTF-8 strings).
  void attribute(const std::string& name, const std::string& value);
  // Closes the file in memory, seals it and writes its bytes to the path. A failed write
  // throws Error (bad_input) naming the file and strerror(errno), errno kept for AtomicFile.
  void close();

  struct MemoryImage;  // the core driver's buffer, handed to mlsr when HDF5 closes the file

 private:
  void ensure_groups(const std::string& name);
  std::string path_;
  int descriptor_ = -1;
  std::unique_ptr<MemoryImage> image_;
  std::unique_ptr<H5::H5File> file_;
};

// What a dataset holds, before reading it: its type class and shape (rank 0: a scalar).
enum class Hdf5TypeClass { integer, floating, string, other };
struct Hdf5DatasetInfo {
  Hdf5TypeClass type = Hdf5TypeClass::other;
  bool variable_length = false;  // strings only: variable-length (h5py's default) or fixed-length (mlsr's)
  std::vector<std::int64_t> shape;
};

// Reading checks the storage (a dataset whose stored bytes are fewer than its
// shape needs is reported, not read) and converts to the asked type; shape and
// value checks against the format are the caller's (hdf5_input.hpp).
class Hdf5Reader {
 public:
  explicit Hdf5Reader(const std::string& path);  // checks the seal (check_hdf5_seal) first
  bool sealed() const { return sealed_; }
  ~Hdf5Reader();
  const std::string& path() const { return path_; }
  bool has(const std::string& name) const;
  bool has_attribute(const std::string& name) const;
  Hdf5DatasetInfo info(const std::string& name) const;  // throws Error when missing or not a dataset
  Eigen::MatrixXd matrix(const std::string& name) const;  // 1-D datasets read as a column
  Eigen::VectorXd vector(const std::string& name) const;
  std::vector<double> doubles(const std::string& name, std::vector<std::int64_t>* shape = nullptr) const;
  std::vector<std::int32_t> ints(const std::string& name, std::vector<std::int64_t>* shape = nullptr) const;
  std::vector<std::uint8_t> bytes(const std::string& name, std::vector<std::int64_t>* shape = nullptr) const;
  std::vector<std::int64_t> wide_ints(const std::string& name) const;
  std::vector<std::string> strings(const std::string& name) const;
  double scalar(const std::string& name) const;
  std::int64_t integer(const std::string& name) const;
  std::string attribute(const std::string& name) const;

 private:
  std::string path_;
  bool sealed_ = false;
  std::unique_ptr<H5::H5File> file_;
};

// Temporary-file-and-rename for any writer: write(fill) runs fill(path()) on the
// temporary file; commit() renames it to the final name; the destructor removes an
// uncommitted temporary file. A failed write or rename (a full disk, a file-size limit,
// a read-only or removed folder) becomes an Error naming the final file and the system's
// reason (errno), of kind bad_input (the command line exits 1); the temporary file is
// removed at once and the final name is left as it was (nothing partial).
class AtomicFile {
 public:
  explicit AtomicFile(std::string final_path);
  ~AtomicFile();
  const std::string& path() const { return temporary_; }
  const std::string& final_path() const { return final_; }
  void write(const std::function<void(const std::string& temporary)>& fill);
  void commit();

 private:
  std::string final_, temporary_;
  bool committed_ = false;
};

}  // namespace mlsr
