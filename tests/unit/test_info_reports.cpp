// `mlsr info` on what issue #26 found it misreporting: the layer count of a [layers_auto]
// problem (was 0) and the sweep the DP runs when sweep = "gauss-seidel" is asked for a
// mode that sweeps by input (was silent).
#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace mlsr {
namespace {

std::string with(std::string text, const std::string& anchor, const std::string& insert) {
  const auto at = text.find(anchor);
  if (at == std::string::npos) throw std::runtime_error("the experiment has no '" + anchor + "'");
  return text.insert(at, insert);
}

TEST(InfoReports, LayersAutoReportsItsCountNotZero) {
  const std::string dir = test::make_temp_dir("info_layers_auto");
  const std::string text = test::read_file(test::source_path("experiments/carpark1d_auto.toml"));
  // count = 2 as given, and count = "auto" (the search decides: null).
  test::write_file(dir + "/fixed.toml", text);
  std::string searched = text;
  searched.replace(searched.find("count = 2"), 9, "count = \"auto\"");
  test::write_file(dir + "/searched.toml", searched);
  const test::CommandResult fixed = test::run_mlsr("info " + dir + "/fixed.toml --json");
  ASSERT_EQ(fixed.exit_code, 0) << fixed.err;
  EXPECT_EQ(nlohmann::json::parse(fixed.out).at("num_layers"), 2);
  const test::CommandResult auto_count = test::run_mlsr("info " + dir + "/searched.toml --json");
  ASSERT_EQ(auto_count.exit_code, 0) << auto_count.err;
  EXPECT_TRUE(nlohmann::json::parse(auto_count.out).at("num_layers").is_null()) << auto_count.out;
}

TEST(InfoReports, GaussSeidelOutsideTheExactModeIsReportedAsJacobi) {
  const std::string dir = test::make_temp_dir("info_sweep");
  const std::string text = test::read_file(test::source_path("experiments/carpark1d.toml"));
  std::string gauss = text;
  ASSERT_NE(gauss.find("[synthesis]\n"), std::string::npos);
  gauss.replace(gauss.find("[synthesis]\n"), 12, "[synthesis]\nsweep = \"gauss-seidel\"\n");
  test::write_file(dir + "/exact.toml", gauss);
  test::write_file(dir + "/separable.toml", with(gauss, "[spec]", "[abstraction]\nmethod = \"separable\"\n\n"));
  const test::CommandResult exact = test::run_mlsr("info " + dir + "/exact.toml --json");
  ASSERT_EQ(exact.exit_code, 0) << exact.err;
  EXPECT_EQ(nlohmann::json::parse(exact.out).at("sweep"), "gauss-seidel");
  const test::CommandResult separable = test::run_mlsr("info " + dir + "/separable.toml --json");
  ASSERT_EQ(separable.exit_code, 0) << separable.err;
  EXPECT_EQ(nlohmann::json::parse(separable.out).at("sweep"), "jacobi");
  const test::CommandResult text_out = test::run_mlsr("info " + dir + "/separable.toml");
  ASSERT_EQ(text_out.exit_code, 0) << text_out.err;
  EXPECT_NE(text_out.out.find("sweep        jacobi (sweep = \"gauss-seidel\" applies to the exact abstraction only; the "
                              "separable mode runs Jacobi sweeps)"),
            std::string::npos)
      << text_out.out;
}

}  // namespace
}  // namespace mlsr
