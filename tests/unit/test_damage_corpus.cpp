// A seeded corpus of randomly damaged hand-off files (issue #26): a small car park
// policy and its VERIFY.h5 with 1, 4 or 32 bytes overwritten at random offsets,
// truncated at a random length, or with random bytes appended, each read by the mlsr
// binary as a subprocess (`mlsr query`, `mlsr verify`, `mlsr plot --verify`).
//
// Two corpora:
//  - as damaged: the seal (common/files/hdf5_seal.hpp) must refuse every changed file with
//    exit 1 and a message naming the file and "damaged", before HDF5 parses it;
//  - sealed again after the damage (as if the digest had been recomputed): the HDF5
//    library and mlsr's validation meet the damaged bytes themselves; every case must
//    exit 0 or 1 (verify of a policy that is still accepted: 0, 1 or 2), never a signal,
//    exit 3 or a hang (each command runs under `timeout`).
// The text files mlsr reads get a smaller corpus of the same damages: a problem file (as
// `mlsr tune` writes it: plain TOML; read by `mlsr info`) and an ε–δ sweep CSV (`mlsr
// quantify --sweep`; read by `mlsr plot --sweep`): each exits 0 or 1.
// A failing case is kept under the test's temporary directory and its seed and damage
// are printed, so that it can be reproduced.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "common/core/error.hpp"
#include "common/files/hdf5_seal.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"
#include "verify/verify_file.hpp"

namespace mlsr {
namespace {

namespace fs = std::filesystem;

struct GoodFiles {
  std::string dir, policy, verify;
};

const GoodFiles& good_files() {
  static const GoodFiles g = [] {
    GoodFiles k;
    k.dir = test::make_temp_dir("damage_corpus");
    Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
    const PolicyTable t = make_policy_table(synthesize(p));
    k.policy = k.dir + "/good.policy.h5";
    write_policy_file(k.policy, t);
    VerifyOptions o = default_verify_options(t);
    o.samples = 10;
    o.horizon = 40;
    o.every = 8;
    k.verify = k.dir + "/good.verify.h5";
    write_verify_file(k.verify, t, verify_policy(t, o));
    return k;
  }();
  return g;
}

enum class DamageKind { overwrite, truncate, append };

struct Damage {
  DamageKind kind = DamageKind::overwrite;
  std::uint64_t offset = 0;  // first byte overwritten, or the new length (truncate)
  std::uint64_t count = 0;   // bytes overwritten or appended
  std::uint64_t seed = 0;    // of the random bytes written
  std::string describe() const {
    switch (kind) {
      case DamageKind::overwrite:
        return std::to_string(count) + " bytes overwritten at " + std::to_string(offset) + " (seed " + std::to_string(seed) + ")";
      case DamageKind::truncate: return "truncated to " + std::to_string(offset) + " bytes";
      default: return std::to_string(count) + " bytes appended (seed " + std::to_string(seed) + ")";
    }
  }
};

// The corpus of one file of `size` bytes: per 1, 4 and 32 bytes `per_width` overwrites at
// uniform offsets, `per_width` truncations and `per_width / 2` appends. Every damage changes
// the file (overwritten bytes are XORed with non-zero values).
std::vector<Damage> corpus_for(std::uint64_t size, int per_width, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Damage> out;
  for (const std::uint64_t width : {1u, 4u, 32u})
    for (int k = 0; k < per_width; ++k)
      out.push_back({DamageKind::overwrite, std::uniform_int_distribution<std::uint64_t>(0, size - width)(rng), width, rng()});
  for (int k = 0; k < per_width; ++k)
    out.push_back({DamageKind::truncate, std::uniform_int_distribution<std::uint64_t>(0, size - 1)(rng), 0, 0});
  for (int k = 0; k < per_width / 2; ++k)
    out.push_back({DamageKind::append, 0, std::uniform_int_distribution<std::uint64_t>(1, 64)(rng), rng()});
  return out;
}

void apply(const Damage& d, const std::string& path) {
  std::string bytes = test::read_file(path);
  std::mt19937_64 rng(d.seed);
  std::uniform_int_distribution<int> nonzero(1, 255), any(0, 255);
  if (d.kind == DamageKind::overwrite)
    for (std::uint64_t k = 0; k < d.count; ++k)
      bytes[d.offset + k] = static_cast<char>(static_cast<unsigned char>(bytes[d.offset + k]) ^ nonzero(rng));
  else if (d.kind == DamageKind::truncate)
    bytes.resize(d.offset);
  else
    for (std::uint64_t k = 0; k < d.count; ++k) bytes += static_cast<char>(any(rng));
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

// The command under `timeout`: a hang is exit 124, a signal 128 + its number. `mlsr plot`
// is given an output directory below a regular file: it reads its inputs and makes the
// figures' data, then fails to write them (exit 1, "cannot write '…/figures/…'") instead
// of spending a second in gnuplot; that outcome counts as exit 0 (the inputs were read).
test::CommandResult run_limited(const std::string& arguments) {
  test::CommandResult r = test::run_command("timeout -k 5 60 " + test::mlsr_binary() + " " + arguments);
  if (arguments.rfind("plot ", 0) == 0 && r.exit_code == 1 && r.err.find("cannot write '") != std::string::npos &&
      r.err.find("/figures/") != std::string::npos)
    r.exit_code = 0;
  return r;
}

// Where plot writes: below a regular file (see run_limited).
std::string unwritable_dir() { return good_files().dir + "/good.policy.h5/figures"; }

// The first byte after the seal's three checked lines: the comment and padding from here
// to the end of the user block are not read by anyone (hdf5_seal.hpp).
std::uint64_t seal_comment_start(const std::string& path) {
  const std::string head = test::read_file(path).substr(0, static_cast<std::size_t>(hdf5_seal_bytes));
  std::size_t at = 0;
  for (int line = 0; line < 3; ++line) at = head.find('\n', at) + 1;
  return at;
}

struct Tally {
  int cases = 0, accepted = 0, refused = 0;
};

// The commands that read one damaged file, in order (a later one runs when the earlier exit 0).
using Reader = std::function<std::vector<std::string>(const std::string& damaged_path)>;

// One case: the outcome is acceptable when
//  - resealed: every command exits 0 or 1 (verify: also 2, a violated bound of a policy
//    whose values still pass validation), and an accepted file gives the good file's
//    stdout for the first command (everything it read passed its checksums: the same data);
//  - as damaged: exit 1 naming the file and "damaged", except for a damage only in the
//    seal's unread comment, which must give the good file's stdout.
void run_corpus(const std::string& good, const std::string& tag, int per_width, std::uint64_t seed, bool reseal,
                const Reader& commands, Tally& tally) {
  const std::string dir = good_files().dir + "/" + tag;
  fs::create_directories(dir);
  const auto size = static_cast<std::uint64_t>(fs::file_size(good));
  const std::uint64_t comment = seal_comment_start(good);
  const test::CommandResult expected = run_limited(commands(good).front());
  ASSERT_EQ(expected.exit_code, 0) << expected.err;
  for (const Damage& d : corpus_for(size, per_width, seed)) {
    const std::string path = dir + "/case.h5";
    fs::copy_file(good, path, fs::copy_options::overwrite_existing);
    apply(d, path);
    if (reseal) {
      try {
        seal_hdf5_file(path);
      } catch (const Error&) {
        // The damage removed the HDF5 signature after the user block: nothing to seal; read as damaged.
      }
    }
    const bool unread = d.kind == DamageKind::overwrite && d.offset >= comment &&
                        d.offset + d.count <= static_cast<std::uint64_t>(hdf5_seal_bytes);
    ++tally.cases;
    std::string why;
    int first_exit = -1;
    for (const std::string& command : commands(path)) {
      const test::CommandResult r = run_limited(command);
      const bool is_verify = command.rfind("verify ", 0) == 0;
      const bool first = first_exit < 0;
      if (first) first_exit = r.exit_code;
      if (!(r.exit_code == 0 || r.exit_code == 1 || (is_verify && r.exit_code == 2)))
        why = "exited " + std::to_string(r.exit_code);
      else if (first && r.exit_code == 0 && r.out != expected.out)
        why = "accepted it with another result:\n" + r.out + "\ninstead of\n" + expected.out;
      else if (first && !reseal && !unread &&
               !(r.exit_code == 1 && r.err.find(path) != std::string::npos && r.err.find("damaged") != std::string::npos))
        why = "did not refuse it as damaged";
      else if (first && !reseal && unread && r.exit_code != 0)
        why = "refused a damage of the seal's unread comment";
      if (!why.empty()) {
        const std::string kept = dir + "/failed_" + std::to_string(tally.cases) + ".h5";
        fs::copy_file(path, kept, fs::copy_options::overwrite_existing);
        ADD_FAILURE() << tag << ": " << d.describe() << " (kept as " << kept << "): `mlsr " << command << "` " << why
                      << " (exit " << r.exit_code << ")\n" << r.err;
        break;
      }
      if (r.exit_code != 0) break;  // refused: the later commands read the same file
    }
    if (why.empty()) (first_exit == 0 ? tally.accepted : tally.refused) += 1;
  }
}

std::vector<std::string> policy_commands(const std::string& path) {
  return {"query " + quoted(path) + " --x0 5.5", "verify " + quoted(path) + " --samples 3 --every 20 --horizon 30 --threads 1"};
}

std::vector<std::string> verify_commands(const std::string& path) {
  return {"plot " + quoted(good_files().policy) + " --verify " + quoted(path) + " --no-svg --json -o " + quoted(unwritable_dir())};
}

// 3 × 40 overwrites + 40 truncations + 20 appends = 180 cases per file and corpus.
constexpr int per_width = 40;

TEST(DamageCorpus, EveryDamagedPolicyIsRefusedAsDamaged) {
  Tally t;
  run_corpus(good_files().policy, "policy", per_width, 2601, false, policy_commands, t);
  EXPECT_EQ(t.cases, 180);
  EXPECT_GE(t.refused, t.cases - 3);  // the rest: damages of the seal's unread comment (checked in run_corpus)
  std::cout << "policy corpus: " << t.cases << " cases, " << t.refused << " refused\n";
}

TEST(DamageCorpus, EveryDamagedVerifyFileIsRefusedAsDamaged) {
  Tally t;
  run_corpus(good_files().verify, "verify", per_width, 2602, false, verify_commands, t);
  EXPECT_EQ(t.cases, 180);
  EXPECT_GE(t.refused, t.cases - 3);
  std::cout << "verify corpus: " << t.cases << " cases, " << t.refused << " refused\n";
}

TEST(DamageCorpus, ResealedDamagedPoliciesNeverCrash) {
  Tally t;
  run_corpus(good_files().policy, "policy_resealed", per_width, 2603, true, policy_commands, t);
  EXPECT_EQ(t.cases, 180);
  std::cout << "resealed policy corpus: " << t.cases << " cases, " << t.accepted << " accepted, " << t.refused
            << " refused\n";
}

TEST(DamageCorpus, ResealedDamagedVerifyFilesNeverCrash) {
  Tally t;
  run_corpus(good_files().verify, "verify_resealed", per_width, 2604, true, verify_commands, t);
  EXPECT_EQ(t.cases, 180);
  std::cout << "resealed verify corpus: " << t.cases << " cases, " << t.accepted << " accepted, " << t.refused
            << " refused\n";
}

// The relation shapes' own datasets (issue #24: /layers/shape, /layers/box, /layers/K,
// /inputs/margin of a box relation with an optimised gain; /reduction/shape, /reduction/box of
// a box R_r), met by the HDF5 library and mlsr's readers themselves (resealed): 67 cases each
// (15 per overwrite width), every one exits 0 or 1 and an accepted file reads as the good one.
TEST(DamageCorpus, ResealedDamagedRelationShapePoliciesNeverCrash) {
  struct Case {
    const char* problem;
    const char* tag;
    std::string x0;
    std::uint64_t seed;
  };
  for (const Case& c : {Case{"experiments/unstable1d.toml", "box_feedback", "-1", 2607},
                        Case{"experiments/benchmarks/bas4d_reduced_box.toml", "box_reduction", "20,20,33,33", 2608}}) {
    const std::string good = good_files().dir + "/" + c.tag + ".policy.h5";
    write_policy_file(good, make_policy_table(synthesize(load_problem(test::source_path(c.problem)))));
    const std::string x0 = c.x0;
    Tally t;
    run_corpus(good, std::string(c.tag) + "_resealed", 15, c.seed, true,
               [&x0](const std::string& path) -> std::vector<std::string> {
                 return {"query " + quoted(path) + " --x0 " + x0,
                         "verify " + quoted(path) + " --samples 2 --every 4000 --horizon 20 --threads 1"};
               },
               t);
    EXPECT_EQ(t.cases, 67) << c.tag;
    std::cout << c.tag << " resealed corpus: " << t.cases << " cases, " << t.accepted << " accepted, " << t.refused
              << " refused\n";
  }
}

// The damages of one text file: the same kinds, fewer (per_width cases per kind).
void run_text_corpus(const std::string& good, const std::string& tag, const std::string& suffix, int per, std::uint64_t seed,
                     const std::function<std::string(const std::string&)>& command, Tally& tally) {
  const std::string dir = good_files().dir + "/" + tag;
  fs::create_directories(dir);
  for (const Damage& d : corpus_for(static_cast<std::uint64_t>(fs::file_size(good)), per, seed)) {
    const std::string path = dir + "/case" + suffix;
    fs::copy_file(good, path, fs::copy_options::overwrite_existing);
    apply(d, path);
    ++tally.cases;
    const std::string c = command(path);
    const test::CommandResult r = run_limited(c);
    if (r.exit_code != 0 && r.exit_code != 1) {
      const std::string kept = dir + "/failed_" + std::to_string(tally.cases) + suffix;
      fs::copy_file(path, kept, fs::copy_options::overwrite_existing);
      ADD_FAILURE() << tag << ": " << d.describe() << " (kept as " << kept << "): `mlsr " << c << "` exited " << r.exit_code
                    << "\n" << r.err;
      continue;
    }
    (r.exit_code == 0 ? tally.accepted : tally.refused) += 1;
  }
}

TEST(DamageCorpus, DamagedProblemAndSweepFilesNeverCrash) {
  Tally problems, sweeps;
  run_text_corpus(test::source_path("experiments/carpark1d.toml"), "problem", ".toml", 12, 2605,
                  [](const std::string& path) { return "info " + quoted(path) + " --json"; }, problems);
  const std::string sweep = good_files().dir + "/good.sweep.csv";
  test::write_file(sweep, "# epsilon-delta sweep\nepsilon,delta,r,lambda\n0.1,0.5,1.3,0.2\n0.2,0.1,0.25,0.3\n0.3,0.01,0.02,0.4\n");
  run_text_corpus(sweep, "sweep", ".csv", 4, 2606,
                  [](const std::string& path) {
                    return "plot " + quoted(good_files().policy) + " --sweep " + quoted(path) + " --no-svg -o " +
                           quoted(unwritable_dir());
                  },
                  sweeps);
  EXPECT_EQ(problems.cases, 54);  // 4.5 per: 3 widths, truncations, half as many appends
  EXPECT_EQ(sweeps.cases, 18);
  std::cout << "problem corpus: " << problems.cases << " cases, " << problems.accepted << " accepted, " << problems.refused
            << " refused; sweep corpus: " << sweeps.cases << " cases, " << sweeps.accepted << " accepted, " << sweeps.refused
            << " refused\n";
}

// NaN in a sweep file used to reach std::sort's comparison (undefined behaviour); now refused.
TEST(DamageCorpus, SweepRowsWithNaNAreRefused) {
  const std::string path = good_files().dir + "/nan.sweep.csv";
  test::write_file(path, "epsilon,delta\n0.1,0.5\nnan,0.2\n0.3,0.1\n");
  const test::CommandResult r = run_limited("plot " + quoted(good_files().policy) + " --sweep " + quoted(path) +
                                            " --no-svg -o " + quoted(unwritable_dir()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("sweep file " + path + ": row 2 has epsilon nan"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace mlsr
