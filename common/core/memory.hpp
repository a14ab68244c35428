// Memory budget helpers: the machine's RAM, the default limit (80 % of it,
// SPEC §3), and human-readable byte counts for messages.
#pragma once

#include <cstdint>
#include <string>

namespace mlsr {

std::int64_t physical_memory_bytes();
std::int64_t default_memory_limit_bytes();
std::string format_bytes(std::int64_t bytes);
// Peak resident set size of this process so far (VmHWM), 0 when unknown.
std::int64_t peak_resident_bytes();

}  // namespace mlsr
