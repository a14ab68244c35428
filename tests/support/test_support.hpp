// Helpers shared by the test suites: paths into the source tree, running the
// mlsr executable and capturing its output, temporary directories.
#pragma once

#include <cmath>
#include <string>

namespace mlsr::test {

// Absolute path of a file in the source tree, e.g. source_path("experiments/carpark1d.toml").
std::string source_path(const std::string& relative);

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs a shell command (quoted by the caller) with stdin from /dev/null, capturing both streams.
CommandResult run_command(const std::string& command);

// The `mlsr` the tests run: the build's, or $MLSR_TEST_BINARY when set (e.g. the sanitizer
// build's binary, to run a suite's command-line cases under it without instrumenting the tests).
std::string mlsr_binary();

// Runs `mlsr_binary()` with the given argument string (shell-quoted by the caller).
CommandResult run_mlsr(const std::string& arguments);

// A fresh empty directory under the system temp dir, removed by the caller if wanted.
std::string make_temp_dir(const std::string& tag);

// Writes `text` to `path` (overwrites).
void write_file(const std::string& path, const std::string& text);
std::string read_file(const std::string& path);

// experiments/carpark1d.toml on 1000 cells with the snapped abstraction (a few tens of KiB,
// below its DP; the default rule takes policy steps there), written to dir/carpark_1000.toml;
// returns the path. Throws if the experiment file no longer has the keys it replaces.
std::string write_carpark_1000(const std::string& dir);

// The standard normal's mass Φ(b) − Φ(a), via erfc on the tail side (an oracle of the
// tests' own, independent of common/model/gaussian.hpp).
inline double normal_mass(double a, double b) {
  auto upper = [](double x) { return 0.5 * std::erfc(x / std::sqrt(2.0)); };
  if (a >= 0) return upper(a) - upper(b);
  if (b <= 0) return upper(-b) - upper(-a);
  return 1.0 - upper(-a) - upper(b);
}

}  // namespace mlsr::test
