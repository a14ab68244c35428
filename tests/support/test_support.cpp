#include "support/test_support.hpp"

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace mlsr::test {

std::string source_path(const std::string& relative) {
  return std::string(MLSR_SOURCE_DIR) + "/" + relative;
}

std::string make_temp_dir(const std::string& tag) {
  static std::mt19937_64 rng(std::random_device{}());
  auto dir = std::filesystem::temp_directory_path() /
             ("mlsr-test-" + tag + "-" + std::to_string(rng()));
  std::filesystem::create_directories(dir);
  return dir.string();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << text;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot read " + path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string write_carpark_1000(const std::string& dir) {
  std::string text = read_file(source_path("experiments/carpark1d.toml"));
  const std::string cells = "cells = [200]", spec = "[spec]\n";
  if (text.find(cells) == std::string::npos || text.find(spec) == std::string::npos)
    throw std::runtime_error("experiments/carpark1d.toml: no '" + cells + "' or '[spec]' to replace");
  text.replace(text.find(cells), cells.size(), "cells = [1000]");
  text.replace(text.find(spec), spec.size(), "[abstraction]\nmethod = \"snapped\"\n\n[spec]\n");
  const std::string path = dir + "/carpark_1000.toml";
  write_file(path, text);
  return path;
}

CommandResult run_command(const std::string& command) {
  const std::string dir = make_temp_dir("cmd");
  const std::string out = dir + "/out", err = dir + "/err";
  const int status = std::system((command + " >" + out + " 2>" + err + " </dev/null").c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(out);
  r.err = read_file(err);
  std::filesystem::remove_all(dir);
  return r;
}

std::string mlsr_binary() {
  const char* other = std::getenv("MLSR_TEST_BINARY");
  return other && *other ? other : MLSR_BINARY;
}

CommandResult run_mlsr(const std::string& arguments) { return run_command(mlsr_binary() + " " + arguments); }

}  // namespace mlsr::test
