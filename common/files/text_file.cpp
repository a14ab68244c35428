#include "common/files/text_file.hpp"

#include <fstream>

#include "common/core/error.hpp"
#include "common/files/hdf5_io.hpp"

namespace mlsr {

void write_text_file(const std::string& path, const std::string& text) {
  AtomicFile file(path);
  file.write([&](const std::string& temporary) {
    std::ofstream f(temporary, std::ios::binary);
    if (!f) throw Error("cannot create " + temporary);
    f << text;
    f.close();  // flushes: a full disk or a file-size limit fails here at the latest
    if (!f) throw Error("writing " + temporary + " failed");
  });
  file.commit();
}

}  // namespace mlsr
