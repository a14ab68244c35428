// A text output file (tuned problems, reports, figure data and scripts) written whole or not
// at all: write_text_file writes `text` to a temporary file beside `path` and renames it
// (AtomicFile, hdf5_io.hpp). A failed write (a full disk, a file-size limit, a read-only or
// removed folder) throws Error (bad input) naming `path` and the system's reason, and leaves
// no partial file; an earlier file at `path` stays as it was.
#pragma once

#include <string>

namespace mlsr {

void write_text_file(const std::string& path, const std::string& text);

}  // namespace mlsr
