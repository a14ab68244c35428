#include "common/files/hdf5_seal.hpp"

#include <openssl/evp.h>

#include <array>
#include <cstring>
#include <fstream>
#include <memory>
#include <vector>

#include "common/core/error.hpp"

namespace mlsr {
namespace {

constexpr char hdf5_signature[] = "\x89HDF\r\n\x1a\n";  // 8 bytes, the start of an HDF5 superblock
constexpr std::size_t signature_bytes = 8;
constexpr char seal_magic[] = "mlsr-seal 1\n";

bool starts_with_signature(const std::string& bytes) {
  return bytes.size() >= signature_bytes && std::memcmp(bytes.data(), hdf5_signature, signature_bytes) == 0;
}

// The first `count` bytes at `offset` (fewer at the end of the file).
std::string read_at(std::ifstream& f, std::int64_t offset, std::size_t count) {
  f.clear();
  f.seekg(offset);
  std::string out(count, '\0');
  f.read(out.data(), static_cast<std::streamsize>(count));
  out.resize(static_cast<std::size_t>(std::max<std::streamsize>(f.gcount(), 0)));
  return out;
}

std::int64_t file_length(std::ifstream& f) {
  f.clear();
  f.seekg(0, std::ios::end);
  return static_cast<std::int64_t>(f.tellg());
}

// A SHA-256 digest (OpenSSL) fed in pieces; hex() gives its 64 lowercase hex digits.
class Sha256 {
 public:
  explicit Sha256(const std::string& path) : path_(path), ctx_(EVP_MD_CTX_new(), &EVP_MD_CTX_free) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1)
      throw Error(path_ + ": OpenSSL failed to start a SHA-256 digest", ErrorKind::internal);
  }
  void add(const void* data, std::size_t size) {
    if (size > 0 && EVP_DigestUpdate(ctx_.get(), data, size) != 1)
      throw Error(path_ + ": OpenSSL failed to digest the file", ErrorKind::internal);
  }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
    unsigned int size = 0;
    if (EVP_DigestFinal_ex(ctx_.get(), digest.data(), &size) != 1)
      throw Error(path_ + ": OpenSSL failed to finish a SHA-256 digest", ErrorKind::internal);
    static const char* digits = "0123456789abcdef";
    std::string out;
    for (unsigned int k = 0; k < size; ++k) {
      out += digits[digest[k] >> 4];
      out += digits[digest[k] & 15];
    }
    return out;
  }

 private:
  std::string path_;
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx_;
};

// SHA-256 of the bytes from `offset` to the end, as 64 lowercase hex digits.
std::string sha256_from(std::ifstream& f, std::int64_t offset, const std::string& path) {
  Sha256 digest(path);
  f.clear();
  f.seekg(offset);
  std::vector<char> buffer(std::size_t{1} << 20);
  while (f) {
    f.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const std::streamsize got = f.gcount();
    if (got > 0) digest.add(buffer.data(), static_cast<std::size_t>(got));
  }
  if (f.bad()) throw Error("cannot read '" + path + "'");
  return digest.hex();
}

std::string seal_text(const std::string& digest, std::int64_t length) {
  std::string text = std::string(seal_magic) + "sha256 " + digest + "\nbytes " + std::to_string(length) +
                     "\nmlsr seal: SHA-256 and length of this HDF5 file after its 512-byte user block "
                     "(tail -c +513 FILE | sha256sum); a file that does not match is damaged.\n";
  text.resize(static_cast<std::size_t>(hdf5_seal_bytes) - 1, ' ');  // spaces and a last newline: `head -c 512` shows it
  text += '\n';
  return text;
}

[[noreturn]] void damaged(const std::string& path, const std::string& why) {
  throw Error("'" + path + "' is damaged: " + why +
              "; it was changed after mlsr wrote it (a disk or transfer error, or an edit): write it again");
}

}  // namespace

void seal_hdf5_file(const std::string& path) {
  std::int64_t length = 0;
  std::string digest;
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw Error("cannot read '" + path + "' to seal it", ErrorKind::internal);
    length = file_length(f);
    if (length < hdf5_seal_bytes + static_cast<std::int64_t>(signature_bytes) ||
        !starts_with_signature(read_at(f, hdf5_seal_bytes, signature_bytes)))
      throw Error("'" + path + "' has no HDF5 superblock after a " + std::to_string(hdf5_seal_bytes) +
                      "-byte user block; cannot seal it",
                  ErrorKind::internal);
    digest = sha256_from(f, hdf5_seal_bytes, path);
  }
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  const std::string text = seal_text(digest, length);
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  f.flush();
  if (!f) throw Error("cannot write the seal of '" + path + "'", ErrorKind::internal);
}

void seal_hdf5_image(char* data, std::size_t size, const std::string& path) {
  const std::size_t block = static_cast<std::size_t>(hdf5_seal_bytes);
  if (size < block + signature_bytes || std::memcmp(data + block, hdf5_signature, signature_bytes) != 0)
    throw Error("'" + path + "' has no HDF5 superblock after a " + std::to_string(hdf5_seal_bytes) +
                    "-byte user block; cannot seal it",
                ErrorKind::internal);
  Sha256 digest(path);
  digest.add(data + block, size - block);
  const std::string text = seal_text(digest.hex(), static_cast<std::int64_t>(size));
  std::memcpy(data, text.data(), text.size());
}

bool check_hdf5_seal(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot open '" + path + "': no such file or not readable");
  const std::int64_t length = file_length(f);
  const std::string head = read_at(f, 0, static_cast<std::size_t>(hdf5_seal_bytes));
  if (starts_with_signature(head)) return false;
  const std::size_t magic = std::strlen(seal_magic);
  if (head.compare(0, magic, seal_magic) != 0)
    throw Error("cannot open '" + path + "' as HDF5: it starts with neither the mlsr seal nor the HDF5 signature " +
                "(damaged, or not a file written by mlsr); expected a file written by mlsr");
  // The seal's first three lines, exactly as seal_text writes them (the comment after them
  // is not read: a later version may word it differently).
  if (head.size() != static_cast<std::size_t>(hdf5_seal_bytes)) damaged(path, "it is shorter than its seal");
  const std::string digest = head.substr(magic + 7, 64);
  const std::size_t bytes_at = magic + 7 + 64 + 1 + 6;
  const std::size_t bytes_end = head.find('\n', bytes_at);
  const std::string bytes = bytes_end == std::string::npos ? "" : head.substr(bytes_at, bytes_end - bytes_at);
  const bool readable = head.compare(magic, 7, "sha256 ") == 0 && digest.size() == 64 &&
                        digest.find_first_not_of("0123456789abcdef") == std::string::npos &&
                        head.compare(magic + 7 + 64, 7, "\nbytes ") == 0 && !bytes.empty() && bytes.size() < 19 &&
                        bytes.find_first_not_of("0123456789") == std::string::npos && (bytes == "0" || bytes[0] != '0');
  if (!readable) damaged(path, "its seal (the first 512 bytes) is unreadable");
  const std::int64_t sealed_length = std::stoll(bytes);
  if (length != sealed_length)
    damaged(path, "it has " + std::to_string(length) + " bytes, its seal says " + std::to_string(sealed_length) +
                      (length < sealed_length ? " (truncated)" : " (bytes appended)"));
  if (sha256_from(f, hdf5_seal_bytes, path) != digest)
    damaged(path, "its SHA-256 digest does not match the one in its seal");
  return true;
}

}  // namespace mlsr
