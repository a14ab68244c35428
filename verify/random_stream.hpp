// Reproducible random streams for the verifier (SPEC §8).
//
// RandomEngine is xoshiro256++ (Blackman & Vigna): a 64-bit UniformRandomBitGenerator
// with 32 bytes of state, fast to seed, usable with the Boost.Random distributions.
// stream_engine(seed, a, b) gives the engine of one independent stream, e.g. trajectory b
// of initial state a: its state is filled by splitmix64 from a hash of (seed, a, b), so
// that the stream depends on nothing else (not on the thread that runs it, nor on the
// order of the work). Same arguments → the same sequence, on every platform.
#pragma once

#include <cstdint>
#include <limits>

namespace mlsr {

// One step of splitmix64: advances `state` and returns the next output.
inline std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

class RandomEngine {
 public:
  using result_type = std::uint64_t;
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }

  explicit RandomEngine(std::uint64_t seed = 0) { this->seed(seed); }
  void seed(std::uint64_t seed) {
    for (auto& word : s_) word = splitmix64(seed);
  }
  result_type operator()() {
    const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  bool operator==(const RandomEngine& other) const = default;

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

// The engine of stream (a, b) under `seed`.
inline RandomEngine stream_engine(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t h = seed;
  std::uint64_t key = splitmix64(h);
  h = key ^ (a + 0x632BE59BD9B4E019ULL);
  key = splitmix64(h);
  h = key ^ (b + 0x85157AF5ULL);
  return RandomEngine(splitmix64(h));
}

}  // namespace mlsr
