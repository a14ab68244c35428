// `mlsr tune PROBLEM --budget SECONDS -o OUT.toml` (issue #35): a bad --budget exits 1 naming
// the value, writing nothing; a problem with explicit [[layers]] needs --budget. (The car park
// tuned and re-synthesised bit for bit: tests/slow/test_tune_slow.cpp.)
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "synth/search/variant_search.hpp"

namespace mlsr {
namespace {

using test::run_mlsr;
using test::source_path;

TEST(TuneCommand, BadBudgetIsRefusedNamingTheValue) {
  const std::string dir = test::make_temp_dir("tune_budget");
  const std::string problem = source_path("experiments/carpark1d.toml");
  for (const std::string b : {"0", "-5", "abc", "1e999", "nan", "3s"}) {
    const auto r = run_mlsr("tune '" + problem + "' --budget '" + b + "' -o '" + dir + "/o.toml'");
    EXPECT_EQ(r.exit_code, 1) << b;
    EXPECT_NE(r.err.find("--budget '" + b + "'"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("a number > 0"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/o.toml"));
  }
  const auto missing = run_mlsr("tune '" + problem + "' -o '" + dir + "/o.toml'");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("needs --budget SECONDS"), std::string::npos) << missing.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/o.toml"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mlsr
