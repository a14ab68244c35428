// VERIFY.h5: everything the verifier measured (SPEC §8), for plots and for other tools.
// Layout (C order, 0-based indices) documented in docs/verify-format.md. Written
// atomically (temporary file + rename); no timestamps, so the same result gives the
// same bytes (except /settings/threads, which records the thread count used).
#pragma once

#include <string>

#include "common/files/policy_table.hpp"
#include "verify/verifier.hpp"

namespace mlsr {

// The root attribute `format` of a VERIFY.h5 (read back by plots/verification_data.hpp).
inline constexpr const char* verify_file_format = "mlsr-verify-1";

// Throws Error naming the file on failure; never leaves a half-written file.
void write_verify_file(const std::string& path, const PolicyTable& table, const VerifyResult& result);

}  // namespace mlsr
