// The one exception type of mlsr.
//
// Every failure the library reports is an mlsr::Error. `kind` tells the CLI
// which exit code to use (SPEC §11): bad_input → 1 (the user can fix it: a
// malformed file, an unknown key, an infeasible request), internal → 3 (a bug
// or an environment failure). The message names what was wrong, the value and
// what would be accepted; no function that throws leaves a half-written file.
#pragma once

#include <stdexcept>
#include <string>

namespace mlsr {

enum class ErrorKind { bad_input, internal };

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message, ErrorKind kind = ErrorKind::bad_input)
      : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const noexcept { return kind_; }

 private:
  ErrorKind kind_;
};

// Throws Error(message, internal) when `condition` is false. For invariants
// whose violation is a bug, not bad input.
inline void ensure(bool condition, const std::string& message) {
  if (!condition) throw Error("internal error: " + message, ErrorKind::internal);
}

}  // namespace mlsr
