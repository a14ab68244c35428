// `mlsr run` end to end on the paper's car park (SPEC §9): synthesis, verification
// (a modest sample count), figures and report.md, for the optimised bi-layered
// problem and its single-layer comparison in one directory.
#include <gtest/gtest.h>

#include <filesystem>

#include "plots/gnuplot_driver.hpp"
#include "support/test_support.hpp"

namespace mlsr {
namespace {

namespace fs = std::filesystem;

TEST(RunCarpark, ReportVerdictAndFigures) {
  if (!plots::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const std::string dir = test::make_temp_dir("run-carpark");
  const auto r = test::run_mlsr("run " + test::source_path("experiments/carpark1d.toml") + " " +
                                test::source_path("experiments/carpark1d_layer2.toml") + " -o " + dir +
                                " --samples 100 --every 4 --sweep-points 6");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string report = test::read_file(dir + "/report.md");
  EXPECT_NE(report.find("\nVerification: PASS ("), std::string::npos) << report;
  EXPECT_NE(report.find("## carpark1d\n"), std::string::npos);
  EXPECT_NE(report.find("## carpark1d_layer2\n"), std::string::npos);
  EXPECT_NE(report.find("Bound at the initial state x0 = [-8]"), std::string::npos) << report;
  for (const char* f : {"bounds.png", "bounds.svg", "switching_carpark1d.png", "tradeoff.png",
                        "verification_carpark1d.png", "verification_carpark1d_layer2.png", "carpark1d.policy.h5",
                        "carpark1d.verify.h5", "sweep.csv", "bounds_1.dat"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + f)) << f;
    if (fs::exists(dir + "/" + f)) {
      EXPECT_GT(fs::file_size(dir + "/" + f), 100u) << f;
    }
    if (std::string(f).ends_with(".png")) {
      EXPECT_NE(report.find(std::string("(") + f + ")"), std::string::npos) << f << " not linked from report.md";
    }
  }
  fs::remove_all(dir);
}

TEST(RunCarpark, BadProblemIsExitCode1) {
  const std::string dir = test::make_temp_dir("run-bad");
  test::write_file(dir + "/bad.toml", "name = \"bad\"\n[model]\nA = [[0.9]]\nnonsense = 1\n");
  const auto r = test::run_mlsr("run " + dir + "/bad.toml -o " + dir + "/out");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace mlsr
