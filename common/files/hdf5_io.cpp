#include "common/files/hdf5_io.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <H5Cpp.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

[[noreturn]] void rethrow(const std::string& path, const std::string& what, const H5::Exception& e) {
  throw Error(path + ": HDF5 failed to " + what + ": " + e.getDetailMsg(), ErrorKind::internal);
}

H5::DataSpace space_of(const std::vector<std::int64_t>& shape) {
  std::vector<hsize_t> dims(shape.begin(), shape.end());
  if (dims.empty()) return H5::DataSpace(H5S_SCALAR);
  return H5::DataSpace(static_cast<int>(dims.size()), dims.data());
}

std::int64_t count_of(const std::vector<std::int64_t>& shape) {
  std::int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

// No modification times in object headers: the same content gives the same
// bytes, so runs can be compared file to file. Non-empty arrays are chunked with
// the Fletcher-32 filter (a damaged chunk fails to read); scalars and empty
// datasets are compact (their data lie in the object header, whose checksum the
// 1.10 format checks).
constexpr std::uint64_t chunk_bytes_limit = std::uint64_t{1} << 20;

H5::DSetCreatPropList dataset_layout(const std::vector<std::int64_t>& shape, std::size_t element_size) {
  H5::DSetCreatPropList plist;
  H5Pset_obj_track_times(plist.getId(), false);
  if (shape.empty() || count_of(shape) == 0) {
    plist.setLayout(H5D_COMPACT);
    return plist;
  }
  // Whole-array chunks, halved along the leading axes until one holds at most 1 MiB.
  std::vector<hsize_t> chunk(shape.begin(), shape.end());
  auto bytes = [&] {
    std::uint64_t b = element_size;
    for (auto c : chunk) b *= c;
    return b;
  };
  for (std::size_t k = 0; k < chunk.size(); ++k)
    while (bytes() > chunk_bytes_limit && chunk[k] > 1) chunk[k] = (chunk[k] + 1) / 2;
  plist.setChunk(static_cast<int>(chunk.size()), chunk.data());
  plist.setFletcher32();
  return plist;
}

template <typename T>
void write_array(H5::H5File& file, const std::string& path, const std::string& name, const T* data,
                 const std::vector<std::int64_t>& shape, const H5::PredType& type) {
  try {
    H5::DataSet ds = file.createDataSet(name, type, space_of(shape), dataset_layout(shape, sizeof(T)));
    if (count_of(shape) > 0) ds.write(data, type);
  } catch (const H5::Exception& e) {
    rethrow(path, "write " + name, e);
  }
}

// A fixed-length, NUL-padded UTF-8 string type of `width` bytes (at least 1).
H5::StrType fixed_string_type(std::size_t width) {
  H5::StrType type(H5::PredType::C_S1, std::max<std::size_t>(width, 1));
  type.setStrpad(H5T_STR_NULLPAD);
  type.setCset(H5T_CSET_UTF8);
  return type;
}

// The text of a fixed-length string of `width` bytes: up to its first NUL (NULLTERM,
// NULLPAD) or without trailing spaces (SPACEPAD).
std::string fixed_string_value(const char* data, std::size_t width, H5T_str_t pad) {
  std::string v(data, width);
  if (pad == H5T_STR_SPACEPAD) {
    const auto end = v.find_last_not_of(' ');
    v.resize(end == std::string::npos ? 0 : end + 1);
  } else if (const auto nul = v.find('\0'); nul != std::string::npos) {
    v.resize(nul);
  }
  return v;
}

// Strings beyond this are not read from a file (a damaged or foreign length).
constexpr std::uint64_t string_bytes_limit = std::uint64_t{1} << 30;

// A contiguous dataset must store every byte its shape needs (a damaged or
// foreign file may claim more); chunked ones are checked by HDF5 while reading.
void check_storage(const H5::DataSet& ds, const std::string& path, const std::string& name, std::int64_t elements) {
  const hid_t plist = H5Dget_create_plist(ds.getId());
  const H5D_layout_t layout = H5Pget_layout(plist);
  H5Pclose(plist);
  if (layout != H5D_CONTIGUOUS || elements == 0) return;
  const hid_t type = H5Dget_type(ds.getId());
  const auto element_size = static_cast<std::int64_t>(H5Tget_size(type));
  H5Tclose(type);
  const auto stored = static_cast<std::int64_t>(H5Dget_storage_size(ds.getId()));
  if (stored != 0 && stored < elements * element_size)
    throw Error(path + ": " + name + " stores " + std::to_string(stored) + " bytes, its shape needs " +
                std::to_string(elements * element_size) + "; the file is damaged");
}

template <typename T>
std::vector<T> read_array(const H5::H5File& file, const std::string& path, const std::string& name,
                          const H5::PredType& type, std::vector<std::int64_t>* shape) {
  try {
    if (!file.nameExists(name))
      throw Error(path + ": missing dataset " + name + "; expected a file written by mlsr");
    H5::DataSet ds = file.openDataSet(name);
    H5::DataSpace space = ds.getSpace();
    const int rank = space.getSimpleExtentNdims();
    std::vector<hsize_t> dims(static_cast<size_t>(std::max(rank, 0)));
    if (rank > 0) space.getSimpleExtentDims(dims.data());
    std::int64_t n = 1;
    for (auto d : dims) {
      if (d > static_cast<hsize_t>(std::int64_t{1} << 40) || (n > 0 && static_cast<std::int64_t>(d) > (std::int64_t{1} << 40) / n))
        throw Error(path + ": " + name + " claims more than 2^40 elements; the file is damaged");
      n *= static_cast<std::int64_t>(d);
    }
    check_storage(ds, path, name, n);
    std::vector<T> out(static_cast<size_t>(n));
    if (n > 0) ds.read(out.data(), type);
    if (shape) shape->assign(dims.begin(), dims.end());
    return out;
  } catch (const H5::Exception& e) {
    throw Error(path + ": cannot read " + name + ": " + e.getDetailMsg() + "; the file is damaged");
  }
}

}  // namespace

// The core driver's buffer, allocated through these callbacks so that its last address
// and size are known and its release at H5Fclose hands it to Hdf5Writer::close instead.
struct Hdf5Writer::MemoryImage {
  void* data = nullptr;
  std::size_t size = 0;
  bool closed = false;  // HDF5 closed the file and released the buffer to us
  ~MemoryImage() { std::free(data); }
};

namespace {

using MemoryImage = Hdf5Writer::MemoryImage;

void* image_malloc(std::size_t size, H5FD_file_image_op_t, void* udata) {
  auto* image = static_cast<MemoryImage*>(udata);
  void* p = std::malloc(size);
  if (p && image->data == nullptr) {  // the file's buffer (the driver allocates one)
    image->data = p;
    image->size = size;
  }
  return p;
}

void* image_memcpy(void* dest, const void* src, std::size_t size, H5FD_file_image_op_t, void*) {
  return std::memcpy(dest, src, size);
}

void* image_realloc(void* ptr, std::size_t size, H5FD_file_image_op_t, void* udata) {
  auto* image = static_cast<MemoryImage*>(udata);
  void* p = std::realloc(ptr, size);
  if (p && (ptr == image->data || image->data == nullptr)) {
    image->data = p;
    image->size = size;
  }
  return p;
}

herr_t image_free(void* ptr, H5FD_file_image_op_t op, void* udata) {
  auto* image = static_cast<MemoryImage*>(udata);
  if (ptr != nullptr && ptr == image->data && op == H5FD_FILE_IMAGE_OP_FILE_CLOSE) {
    image->closed = true;  // kept: Hdf5Writer::close writes it out and the MemoryImage frees it
    return 0;
  }
  if (ptr == image->data) {
    image->data = nullptr;
    image->size = 0;
  }
  std::free(ptr);
  return 0;
}

void* udata_copy(void* udata) { return udata; }  // shared: the writer owns the MemoryImage
herr_t udata_free(void*) { return 0; }

// All of `size` bytes to `descriptor`, retrying short writes and EINTR; false with errno set
// (EFBIG at a file-size limit, ENOSPC on a full disk) otherwise.
bool write_all(int descriptor, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(descriptor, data, std::min<std::size_t>(size, std::size_t{1} << 30));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      if (n == 0) errno = EIO;
      return false;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

[[noreturn]] void write_failed(const std::string& path, int code) {
  errno = code;  // for AtomicFile::write, which names the final file and the reason
  throw Error("cannot write '" + path + "': " + std::strerror(code));
}

}  // namespace

Hdf5Writer::Hdf5Writer(const std::string& path) : path_(path), image_(std::make_unique<MemoryImage>()) {
  H5::Exception::dontPrint();
  descriptor_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (descriptor_ < 0) {
    const int code = errno;
    errno = code;
    throw Error("cannot create '" + path + "': " + std::strerror(code));
  }
  try {
    // The seal's user block, and the 1.10 format (checksummed metadata), pinned at 1.10 so
    // that every reader built on HDF5 ≥ 1.10 (h5py, MATLAB) opens the file. The file lives
    // in memory (core driver without backing store, growing by 1 MiB) until close().
    H5::FileCreatPropList create;
    create.setUserblock(static_cast<hsize_t>(hdf5_seal_bytes));
    H5::FileAccPropList access;
    access.setLibverBounds(H5F_LIBVER_V110, H5F_LIBVER_V110);
    H5FD_file_image_callbacks_t callbacks{image_malloc, image_memcpy, image_realloc, image_free,
                                          udata_copy,   udata_free,   image_.get()};
    if (H5Pset_fapl_core(access.getId(), std::size_t{1} << 20, false) < 0 ||
        H5Pset_file_image_callbacks(access.getId(), &callbacks) < 0)
      throw Error("cannot create '" + path + "': HDF5 refused the in-memory file settings", ErrorKind::internal);
    file_ = std::make_unique<H5::H5File>(path, H5F_ACC_TRUNC, create, access);
  } catch (const H5::Exception& e) {
    ::close(descriptor_);
    descriptor_ = -1;
    throw Error("cannot create '" + path + "': " + e.getDetailMsg());
  } catch (...) {
    ::close(descriptor_);
    descriptor_ = -1;
    throw;
  }
}

Hdf5Writer::~Hdf5Writer() {
  file_.reset();  // in memory: closing cannot fail on the disk
  if (descriptor_ >= 0) ::close(descriptor_);
}

void Hdf5Writer::ensure_groups(const std::string& name) {
  for (size_t pos = name.find('/', 1); pos != std::string::npos; pos = name.find('/', pos + 1)) {
    const std::string group = name.substr(0, pos);
    try {
      if (!file_->nameExists(group)) {
        const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
        H5Pset_obj_track_times(gcpl, false);
        const hid_t g = H5Gcreate2(file_->getId(), group.c_str(), H5P_DEFAULT, gcpl, H5P_DEFAULT);
        H5Pclose(gcpl);
        if (g < 0) throw Error(path_ + ": HDF5 failed to create group " + group, ErrorKind::internal);
        H5Gclose(g);
      }
    } catch (const H5::Exception& e) {
      rethrow(path_, "create group " + group, e);
    }
  }
}

void Hdf5Writer::matrix(const std::string& name, const Eigen::MatrixXd& m) {
  ensure_groups(name);
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  write_array(*file_, path_, name, r.data(), {m.rows(), m.cols()}, H5::PredType::NATIVE_DOUBLE);
}

void Hdf5Writer::vector(const std::string& name, const Eigen::VectorXd& v) {
  ensure_groups(name);
  write_array(*file_, path_, name, v.data(), {v.size()}, H5::PredType::NATIVE_DOUBLE);
}

void Hdf5Writer::array(const std::string& name, const std::vector<double>& data, const std::vector<std::int64_t>& shape) {
  ensure(count_of(shape) == static_cast<std::int64_t>(data.size()), "HDF5 array shape of " + name);
  ensure_groups(name);
  write_array(*file_, path_, name, data.data(), shape, H5::PredType::NATIVE_DOUBLE);
}

void Hdf5Writer::array(const std::string& name, const std::vector<std::int32_t>& data, const std::vector<std::int64_t>& shape) {
  ensure(count_of(shape) == static_cast<std::int64_t>(data.size()), "HDF5 array shape of " + name);
  ensure_groups(name);
  write_array(*file_, path_, name, data.data(), shape, H5::PredType::NATIVE_INT32);
}

void Hdf5Writer::array(const std::string& name, const std::vector<std::uint8_t>& data, const std::vector<std::int64_t>& shape) {
  ensure(count_of(shape) == static_cast<std::int64_t>(data.size()), "HDF5 array shape of " + name);
  ensure_groups(name);
  write_array(*file_, path_, name, data.data(), shape, H5::PredType::NATIVE_UINT8);
}

void Hdf5Writer::strings(const std::string& name, const std::vector<std::string>& values) {
  ensure_groups(name);
  try {
    std::size_t width = 1;
    for (const auto& v : values) width = std::max(width, v.size());
    const H5::StrType type = fixed_string_type(width);
    std::vector<char> buffer(values.size() * width, '\0');
    for (std::size_t k = 0; k < values.size(); ++k) std::copy(values[k].begin(), values[k].end(), buffer.begin() + static_cast<std::ptrdiff_t>(k * width));
    const std::vector<std::int64_t> shape{static_cast<std::int64_t>(values.size())};
    H5::DataSet ds = file_->createDataSet(name, type, space_of(shape), dataset_layout(shape, width));
    if (!values.empty()) ds.write(buffer.data(), type);
  } catch (const H5::Exception& e) {
    rethrow(path_, "write " + name, e);
  }
}

void Hdf5Writer::scalar(const std::string& name, double value) {
  ensure_groups(name);
  write_array(*file_, path_, name, &value, {}, H5::PredType::NATIVE_DOUBLE);
}

void Hdf5Writer::scalar(const std::string& name, std::int64_t value) {
  ensure_groups(name);
  write_array(*file_, path_, name, &value, {}, H5::PredType::NATIVE_INT64);
}

void Hdf5Writer::attribute(const std::string& name, const std::string& value) {
  try {
    const H5::StrType type = fixed_string_type(value.size());
    H5::Group root = file_->openGroup("/");
    H5::Attribute a = root.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
    std::string padded = value;
    padded.resize(std::max<std::size_t>(value.size(), 1), '\0');
    a.write(type, padded.data());
  } catch (const H5::Exception& e) {
    rethrow(path_, "write attribute " + name, e);
  }
}

void Hdf5Writer::close() {
  if (!file_) return;
  // The file's length (the buffer grows in 1 MiB steps): the user block and the HDF5 part's
  // image length (its end of addresses, counted from the block's end), after a flush.
  ssize_t image_length = 0;
  try {
    file_->flush(H5F_SCOPE_GLOBAL);
    image_length = H5Fget_file_image(file_->getId(), nullptr, 0);
    if (image_length <= 0) throw Error(path_ + ": HDF5 failed to tell the file's length", ErrorKind::internal);
    file_->close();
    file_.reset();
  } catch (const H5::Exception& e) {
    rethrow(path_, "close the file", e);
  }
  const std::size_t size = static_cast<std::size_t>(hdf5_seal_bytes) + static_cast<std::size_t>(image_length);
  if (!image_->closed || image_->data == nullptr || size > image_->size)
    throw Error(path_ + ": HDF5 did not hand back the file's bytes at close", ErrorKind::internal);
  char* bytes = static_cast<char*>(image_->data);
  seal_hdf5_image(bytes, size, path_);
  const bool written = write_all(descriptor_, bytes, size);
  const int code = errno;
  std::free(image_->data);
  image_->data = nullptr;
  const int closed = ::close(descriptor_);  // may report a delayed failure (NFS, quota)
  const int close_code = errno;
  descriptor_ = -1;
  if (!written) write_failed(path_, code);
  if (closed != 0) write_failed(path_, close_code);
}

Hdf5Reader::Hdf5Reader(const std::string& path) : path_(path) {
  H5::Exception::dontPrint();
  if (!std::filesystem::exists(path)) throw Error("cannot open '" + path + "': no such file");
  sealed_ = check_hdf5_seal(path);  // before the library parses any byte
  try {
    file_ = std::make_unique<H5::H5File>(path, H5F_ACC_RDONLY);
  } catch (const H5::Exception& e) {
    throw Error("cannot open '" + path + "' as HDF5: " + e.getDetailMsg() +
                (sealed_ ? "; the file is damaged" : "; the file is damaged or not written by mlsr") +
                "; expected a file written by mlsr");
  }
}

Hdf5Reader::~Hdf5Reader() = default;

bool Hdf5Reader::has(const std::string& name) const {
  try {
    // nameExists fails on a missing intermediate group; check each level.
    for (size_t pos = name.find('/', 1); pos != std::string::npos; pos = name.find('/', pos + 1))
      if (!file_->nameExists(name.substr(0, pos))) return false;
    return file_->nameExists(name);
  } catch (const H5::Exception&) {
    return false;
  }
}

bool Hdf5Reader::has_attribute(const std::string& name) const {
  try {
    return file_->openGroup("/").attrExists(name);
  } catch (const H5::Exception&) {
    return false;
  }
}

Hdf5DatasetInfo Hdf5Reader::info(const std::string& name) const {
  if (!has(name)) throw Error(path_ + ": missing dataset " + name + "; expected a file written by mlsr");
  try {
    if (file_->childObjType(name) != H5O_TYPE_DATASET)
      throw Error(path_ + ": " + name + " is not a dataset; expected a file written by mlsr");
    H5::DataSet ds = file_->openDataSet(name);
    Hdf5DatasetInfo info;
    switch (ds.getTypeClass()) {
      case H5T_INTEGER: info.type = Hdf5TypeClass::integer; break;
      case H5T_FLOAT: info.type = Hdf5TypeClass::floating; break;
      case H5T_STRING:
        info.type = Hdf5TypeClass::string;
        info.variable_length = ds.getStrType().isVariableStr();
        break;
      default: info.type = Hdf5TypeClass::other;
    }
    H5::DataSpace space = ds.getSpace();
    const int rank = space.getSimpleExtentNdims();
    std::vector<hsize_t> dims(static_cast<size_t>(std::max(rank, 0)));
    if (rank > 0) space.getSimpleExtentDims(dims.data());
    info.shape.assign(dims.begin(), dims.end());
    return info;
  } catch (const H5::Exception& e) {
    throw Error(path_ + ": cannot read " + name + ": " + e.getDetailMsg() + "; the file is damaged");
  }
}

Eigen::MatrixXd Hdf5Reader::matrix(const std::string& name) const {
  std::vector<std::int64_t> shape;
  const std::vector<double> data = doubles(name, &shape);
  const Eigen::Index rows = shape.empty() ? 1 : shape[0];
  const Eigen::Index cols = shape.size() < 2 ? 1 : static_cast<Eigen::Index>(data.size()) / std::max<Eigen::Index>(rows, 1);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = data[static_cast<size_t>(r * cols + c)];
  return m;
}

Eigen::VectorXd Hdf5Reader::vector(const std::string& name) const {
  const std::vector<double> data = doubles(name);
  return Eigen::Map<const Eigen::VectorXd>(data.data(), static_cast<Eigen::Index>(data.size()));
}

std::vector<double> Hdf5Reader::doubles(const std::string& name, std::vector<std::int64_t>* shape) const {
  return read_array<double>(*file_, path_, name, H5::PredType::NATIVE_DOUBLE, shape);
}

std::vector<std::int32_t> Hdf5Reader::ints(const std::string& name, std::vector<std::int64_t>* shape) const {
  return read_array<std::int32_t>(*file_, path_, name, H5::PredType::NATIVE_INT32, shape);
}

std::vector<std::uint8_t> Hdf5Reader::bytes(const std::string& name, std::vector<std::int64_t>* shape) const {
  return read_array<std::uint8_t>(*file_, path_, name, H5::PredType::NATIVE_UINT8, shape);
}

std::vector<std::int64_t> Hdf5Reader::wide_ints(const std::string& name) const {
  return read_array<std::int64_t>(*file_, path_, name, H5::PredType::NATIVE_INT64, nullptr);
}

std::vector<std::string> Hdf5Reader::strings(const std::string& name) const {
  try {
    if (!has(name)) throw Error(path_ + ": missing dataset " + name + "; expected a file written by mlsr");
    H5::DataSet ds = file_->openDataSet(name);
    if (ds.getTypeClass() != H5T_STRING) throw Error(path_ + ": " + name + " does not hold strings; expected strings");
    if (ds.getSpace().getSimpleExtentNdims() != 1)
      throw Error(path_ + ": " + name + " is not one-dimensional; expected a list of strings");
    // Its own string type: fixed length (mlsr) or variable length (h5py's default), ASCII or UTF-8.
    H5::StrType type = ds.getStrType();
    hsize_t n = 0;
    ds.getSpace().getSimpleExtentDims(&n);
    std::vector<std::string> out;
    if (!type.isVariableStr()) {
      const std::size_t width = type.getSize();
      if (width == 0 || n * width > string_bytes_limit)
        throw Error(path_ + ": " + name + " claims " + std::to_string(n) + " strings of " + std::to_string(width) +
                    " bytes; the file is damaged");
      std::vector<char> buffer(n * width);
      if (n > 0) ds.read(buffer.data(), type);
      for (hsize_t k = 0; k < n; ++k) out.push_back(fixed_string_value(buffer.data() + k * width, width, type.getStrpad()));
      return out;
    }
    if (n > string_bytes_limit) throw Error(path_ + ": " + name + " claims " + std::to_string(n) + " strings; the file is damaged");
    std::vector<char*> pointers(n, nullptr);
    if (n > 0) ds.read(pointers.data(), type);
    for (char* p : pointers) {
      out.emplace_back(p ? p : "");
      std::free(p);
    }
    return out;
  } catch (const H5::Exception& e) {
    throw Error(path_ + ": cannot read " + name + ": " + e.getDetailMsg() + "; the file is damaged");
  }
}

double Hdf5Reader::scalar(const std::string& name) const {
  const auto v = doubles(name);
  if (v.size() != 1) throw Error(path_ + ": " + name + " is not a scalar");
  return v[0];
}

std::int64_t Hdf5Reader::integer(const std::string& name) const {
  const auto v = read_array<std::int64_t>(*file_, path_, name, H5::PredType::NATIVE_INT64, nullptr);
  if (v.size() != 1) throw Error(path_ + ": " + name + " is not a scalar");
  return v[0];
}

std::string Hdf5Reader::attribute(const std::string& name) const {
  try {
    H5::Group root = file_->openGroup("/");
    if (!root.attrExists(name)) throw Error(path_ + ": missing root attribute " + name + "; expected a file written by mlsr");
    H5::Attribute a = root.openAttribute(name);
    if (a.getTypeClass() != H5T_STRING)
      throw Error(path_ + ": root attribute " + name + " is not a string; expected a string");
    if (a.getSpace().getSimpleExtentNpoints() != 1)
      throw Error(path_ + ": root attribute " + name + " holds " + std::to_string(a.getSpace().getSimpleExtentNpoints()) +
                  " values; expected one string");
    // Its own string type (fixed length as mlsr writes it, or variable length as h5py does; ASCII or UTF-8).
    const H5::StrType type = a.getStrType();
    if (type.isVariableStr()) {
      std::string value;
      a.read(type, value);
      return value;
    }
    const std::size_t width = type.getSize();
    if (width == 0 || width > string_bytes_limit)
      throw Error(path_ + ": root attribute " + name + " claims " + std::to_string(width) + " bytes; the file is damaged");
    std::vector<char> buffer(width);
    a.read(type, buffer.data());
    return fixed_string_value(buffer.data(), width, type.getStrpad());
  } catch (const H5::Exception& e) {
    throw Error(path_ + ": cannot read attribute " + name + ": " + e.getDetailMsg() + "; the file is damaged");
  }
}

AtomicFile::AtomicFile(std::string final_path) : final_(std::move(final_path)) {
  static std::atomic<int> counter{0};
  temporary_ = final_ + ".tmp." + std::to_string(getpid()) + "." + std::to_string(counter++);
}

AtomicFile::~AtomicFile() {
  if (!committed_) std::remove(temporary_.c_str());
}

void AtomicFile::write(const std::function<void(const std::string& temporary)>& fill) {
  errno = 0;
  try {
    fill(temporary_);
  } catch (const Error& e) {
    // The system's reason of the failed call (EFBIG, ENOSPC, EROFS, EACCES, ENOENT); the
    // writers' own messages (HDF5's "H5Dwrite failed") do not say it.
    const int code = errno;
    std::remove(temporary_.c_str());
    if (code == 0) throw Error("cannot write '" + final_ + "': " + e.what(), e.kind());
    if (std::strstr(e.what(), std::strerror(code)) != nullptr)  // the writer's message is this reason at the temporary
      throw Error("cannot write '" + final_ + "': " + std::strerror(code) + "; '" + final_ + "' was not changed");
    throw Error("cannot write '" + final_ + "': " + std::strerror(code) + " (" + e.what() + "); '" + final_ +
                "' was not changed");
  }
}

void AtomicFile::commit() {
  std::error_code ec;
  std::filesystem::rename(temporary_, final_, ec);
  if (ec) {
    std::remove(temporary_.c_str());
    throw Error("cannot write '" + final_ + "': moving the finished " + temporary_ + " there failed: " + ec.message() +
                "; '" + final_ + "' was not changed");
  }
  committed_ = true;
}

}  // namespace mlsr
