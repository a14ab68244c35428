// The seal of an mlsr HDF5 file: a whole-file digest that is checked before the HDF5
// library parses anything (docs/policy-format.md, "Damaged files").
//
// A sealed file starts with an HDF5 user block of hdf5_seal_bytes bytes (the HDF5
// superblock follows it; h5py and every HDF5 tool skip the block). The block is text:
//   mlsr-seal 1\n
//   sha256 <64 lowercase hex digits>\n     of bytes [hdf5_seal_bytes, end of file)
//   bytes <decimal length of the whole file>\n
// then a comment line, padded with spaces to hdf5_seal_bytes − 1 and a last '\n' (the
// reader checks the three lines, not the comment: changing it damages nothing HDF5 reads).
// The same check without mlsr: `tail -c +513 FILE | sha256sum`. The digest makes any change after writing
// (overwritten, truncated or appended bytes, an edit by another tool) visible: such a
// file is refused, so that the library never parses damaged metadata (it may crash on
// it: issue #26).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace mlsr {

constexpr std::int64_t hdf5_seal_bytes = 512;

// Writes the seal of a closed file created with a user block of hdf5_seal_bytes
// (Hdf5Writer does both). Throws Error when the file is shorter than the block plus
// the HDF5 signature or has no HDF5 signature after the block.
void seal_hdf5_file(const std::string& path);

// The same seal on a file's bytes in memory (size bytes at data, the user block first):
// writes the block's text into data[0, hdf5_seal_bytes). `path` names the file in errors.
void seal_hdf5_image(char* data, std::size_t size, const std::string& path);

// Checks the seal before any HDF5 parsing. Returns true for a sealed file whose length
// and digest match, false for a file that starts with the HDF5 signature (no seal:
// written by mlsr before seals, or by h5py; it is read without the check). Throws
// Error (bad_input) naming the file and saying "damaged" otherwise: a length or digest
// that does not match, an unreadable seal, or neither a seal nor the HDF5 signature at
// the start.
bool check_hdf5_seal(const std::string& path);

}  // namespace mlsr
