// Plot data (the numbers sent to gnuplot) against values computed independently
// from the PolicyTable, the .dat format, the sweep readers, and — when gnuplot
// is installed — that every figure and `mlsr plot` produce non-empty PNGs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/policy_table.hpp"
#include "plots/bound_chart.hpp"
#include "plots/gnuplot_driver.hpp"
#include "plots/heatmap_chart.hpp"
#include "plots/plot_set.hpp"
#include "plots/run_report.hpp"
#include "plots/switching_chart.hpp"
#include "plots/tradeoff_chart.hpp"
#include "plots/verification_chart.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"

namespace mlsr {
namespace {

namespace fs = std::filesystem;
using plots::DataTable;

const PolicyTable& carpark(const std::string& variant) {
  static std::map<std::string, PolicyTable> cache;
  auto it = cache.find(variant);
  if (it == cache.end()) {
    const Problem p = load_problem(test::source_path("experiments/" + variant + ".toml"));
    it = cache.emplace(variant, make_policy_table(synthesize(p))).first;
  }
  return it->second;
}

// A small 2-D problem (8 × 6 cells) for the heat maps.
const PolicyTable& small2d() {
  static const PolicyTable table = [] {
    const Problem p = parse_problem(R"(
name = "small2d"
[model]
A = [[0.8, 0.0], [0.0, 0.8]]
B = [[1.0, 0.0], [0.0, 1.0]]
C = [[1.0, 0.0], [0.0, 1.0]]
Bw = [[0.5, 0.0], [0.0, 0.5]]
[state_space]
lower = [-4.0, -3.0]
upper = [4.0, 3.0]
cells = [8, 6]
[inputs]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [3, 3]
[abstraction]
tolerance = 1e-6
[spec]
formula = "!p2 U p1"
[spec.regions.p1]
lower = [2.0, -3.0]
upper = [4.0, 0.0]
[spec.regions.p2]
lower = [2.0, 0.0]
upper = [4.0, 3.0]
[[layers]]
epsilon = 2.0
[[layers]]
epsilon = 1.0
[similarity]
D = [[1.0, 0.0], [0.0, 1.0]]
)");
    return make_policy_table(synthesize(p));
  }();
  return table;
}

std::vector<double> parse_row(const std::string& line) {
  std::istringstream in(line);
  std::vector<double> v;
  std::string w;
  while (in >> w) v.push_back(w == "nan" ? std::nan("") : std::stod(w));
  return v;
}

const DataTable& table_named(const std::vector<DataTable>& tables, const std::string& file) {
  for (const auto& t : tables)
    if (t.file == file) return t;
  throw std::runtime_error("no data table " + file);
}

TEST(PlotData, BoundsRowsAreTheInitialDecisionAtEachCellCentre) {
  const PolicyTable& l1 = carpark("carpark1d_layer1");
  const PolicyTable& bi = carpark("carpark1d");
  const auto data = plots::bound_chart_data({&l1, &bi});
  ASSERT_EQ(data.size(), 3u);
  const DataTable& b = table_named(data, "bounds_2.dat");
  EXPECT_EQ(b.columns, (std::vector<std::string>{"x0", "lower_bound", "layer", "dfa_state"}));
  ASSERT_EQ(b.rows.size(), 200u);
  for (size_t k = 0; k < b.rows.size(); ++k) {
    const double x0 = -10.0 + 0.1 * (static_cast<double>(k) + 0.5);  // cell centres, sorted
    EXPECT_NEAR(b.rows[k][0], x0, 1e-9);
    const InitialDecision d = initial_decision(bi, Eigen::VectorXd::Constant(1, b.rows[k][0]));
    EXPECT_DOUBLE_EQ(b.rows[k][1], d.lower_bound) << "x0 = " << x0;
    EXPECT_EQ(b.rows[k][2], d.layer + 1) << "x0 = " << x0;
    EXPECT_EQ(b.rows[k][3], d.dfa_state) << "x0 = " << x0;
  }
  // Specific rows: x0 = -7.95 (row 20) and x0 = 5.45 (row 154, inside P1: accepted, bound 1).
  const InitialDecision far = initial_decision(bi, Eigen::VectorXd::Constant(1, -7.95));
  EXPECT_DOUBLE_EQ(b.rows[20][1], far.lower_bound);
  EXPECT_GT(b.rows[20][1], 0.0);
  EXPECT_DOUBLE_EQ(b.rows[154][1], 1.0);
  // Layer 1 alone: 0 outside P1 (SPEC §9), 1 inside.
  const DataTable& a = table_named(data, "bounds_1.dat");
  EXPECT_DOUBLE_EQ(a.rows[20][1], 0.0);
  EXPECT_DOUBLE_EQ(a.rows[154][1], 1.0);
  const DataTable& r = table_named(data, "bounds_regions.dat");
  ASSERT_EQ(r.rows.size(), 2u);
  EXPECT_EQ(r.rows[0], (std::vector<double>{1, 5, 6}));
  EXPECT_EQ(r.rows[1], (std::vector<double>{2, 6, 10}));
}

TEST(PlotData, DatFormatIsCommentedHeaderThenRows) {
  const PolicyTable& bi = carpark("carpark1d");
  plots::Figure f = plots::bound_chart({&bi});
  const std::string text = plots::format_table(f.data.front(), f.name);
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "# mlsr figure bounds: bounds_1.dat");
  std::getline(in, line);
  EXPECT_EQ(line.rfind("# policy 1: carpark1d (ε = 0.5, 0.1984)", 0), 0u) << line;
  std::getline(in, line);
  std::getline(in, line);
  EXPECT_EQ(line, "# x0 lower_bound layer dfa_state");
  std::getline(in, line);
  const std::vector<double> first = parse_row(line);
  ASSERT_EQ(first.size(), 4u);
  EXPECT_NEAR(first[0], -9.95, 1e-9);
  EXPECT_NEAR(first[1], bi.initial_lower_bound[0], 1e-9 * std::max(1.0, first[1]));
  EXPECT_EQ(plots::format_number(0.5), "0.5");
  EXPECT_EQ(plots::format_number(-0.0), "0");
  EXPECT_EQ(plots::format_number(std::nan("")), "nan");
  EXPECT_EQ(plots::format_number(1.0 / 3.0), "0.3333333333");
  // Every figure's script reads only the data files it writes.
  EXPECT_NE(f.script.find("'bounds_1.dat'"), std::string::npos);
}

TEST(PlotData, SwitchingRowsAreThePolicyArrays) {
  const PolicyTable& bi = carpark("carpark1d");
  const auto data = plots::switching_chart_data(bi);
  ASSERT_EQ(data.size(), 1u);
  const DataTable& s = data.front();
  EXPECT_EQ(s.file, "switching_carpark1d.dat");
  EXPECT_EQ(s.columns, (std::vector<std::string>{"x", "start_layer", "next_from_1", "input_from_1", "value_from_1",
                                                 "next_from_2", "input_from_2", "value_from_2"}));
  ASSERT_EQ(s.rows.size(), 200u);
  const int q = bi.dfa.initial;
  ASSERT_TRUE(bi.dfa.is_active(q));
  for (std::int64_t c = 0; c < 200; ++c) {
    const auto& row = s.rows[static_cast<size_t>(c)];
    EXPECT_NEAR(row[0], bi.centers(c, 0), 1e-12);
    for (int i = 0; i < 2; ++i) {
      const auto k = static_cast<size_t>(bi.index(i, q, c));
      if (bi.present(i, c, q)) {
        EXPECT_EQ(row[static_cast<size_t>(2 + 3 * i)], bi.next_layer[k] + 1);
        if (bi.input[k] >= 0) {
          EXPECT_EQ(row[static_cast<size_t>(3 + 3 * i)], bi.inputs(bi.input[k], 0));
        }
        EXPECT_EQ(row[static_cast<size_t>(4 + 3 * i)], bi.value[k]);
      } else {
        EXPECT_EQ(row[static_cast<size_t>(2 + 3 * i)], 0);
        EXPECT_TRUE(std::isnan(row[static_cast<size_t>(3 + 3 * i)]));
      }
    }
  }
  // Layer 2 exists on 0 ≤ x̂ ≤ 10 only: absent at x̂ = -0.05 (cell 99), present at 0.05 (cell 100).
  EXPECT_EQ(s.rows[99][5], 0);
  EXPECT_GE(s.rows[100][5], 1);
  // The paper's fixed strategy (14): in layer 1 stay for x̂ ≤ 3, switch to 2 for x̂ > 3.
  const auto fixed = plots::switching_chart_data(carpark("carpark1d_fixed")).front();
  EXPECT_EQ(fixed.rows[50][2], 1);   // x̂ = -4.95
  EXPECT_EQ(fixed.rows[140][2], 2);  // x̂ = 4.05
}

TEST(PlotData, TradeoffMarksThePolicyLayers) {
  const PolicyTable& bi = carpark("carpark1d");
  std::vector<plots::SweepRow> sweep = {{0.3, 0.2, true, 0.5}, {0.1, 1.0, false, INFINITY}, {0.5, 0.0, true, 0.0}};
  const auto data = plots::tradeoff_chart_data(sweep, &bi);
  const DataTable& t = table_named(data, "tradeoff.dat");
  ASSERT_EQ(t.rows.size(), 3u);
  EXPECT_EQ(t.rows[0][0], 0.1);  // sorted by ε
  EXPECT_EQ(t.rows[0][2], 0.0);
  const DataTable& l = table_named(data, "tradeoff_layers.dat");
  ASSERT_EQ(l.rows.size(), 3u);  // (1,1), (1,2), (2,2)
  EXPECT_EQ(l.rows[1], (std::vector<double>{bi.epsilon(1), bi.delta(0, 1), 1, 2}));
  EXPECT_EQ(l.rows[2], (std::vector<double>{bi.epsilon(1), bi.delta(1, 1), 2, 2}));
}

TEST(PlotData, SweepFilesInCsvAndJson) {
  const std::string dir = test::make_temp_dir("sweep");
  test::write_file(dir + "/a.csv", "# comment\nepsilon,delta,feasible,r\n0.5,0,1,0\n0.2,0.3,1,0.8\n");
  auto rows = plots::read_sweep_file(dir + "/a.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].epsilon, 0.2);
  EXPECT_EQ(rows[0].delta, 0.3);
  test::write_file(dir + "/b.json", R"({"sweep": [{"epsilon": 0.4, "delta": 0.1, "feasible": true}]})");
  rows = plots::read_sweep_file(dir + "/b.json");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].delta, 0.1);
  test::write_file(dir + "/c.json", R"({"epsilon": [0.4, 0.6], "delta": [0.1, 0.0]})");
  EXPECT_EQ(plots::read_sweep_file(dir + "/c.json").size(), 2u);
  plots::write_sweep_csv(dir + "/d.csv", rows);
  EXPECT_EQ(plots::read_sweep_file(dir + "/d.csv")[0].epsilon, 0.4);
  test::write_file(dir + "/bad.csv", "eps,d\n1,2\n");
  EXPECT_THROW(plots::read_sweep_file(dir + "/bad.csv"), Error);
  fs::remove_all(dir);
}

plots::VerificationData fake_verification() {
  plots::VerificationData v;
  v.problem_name = "fake";
  v.samples = 100;
  v.confidence = 0.99;
  v.pass = false;
  v.states_pass = false;
  v.exits_pass = true;
  v.coupling_sound = true;
  v.x0 = Eigen::MatrixXd(2, 1);
  v.x0 << -1.0, 2.0;
  v.lower_bound = {0.5, 0.9};
  v.empirical = {0.6, 0.5};
  v.ci_low = {0.45, 0.35};
  v.ci_high = {0.74, 0.65};
  v.state_pass = {1, 0};
  v.delta = Eigen::MatrixXd::Constant(1, 1, 0.1);
  v.exit_rate = Eigen::MatrixXd::Constant(1, 1, 0.05);
  v.exit_ci_low = Eigen::MatrixXd::Constant(1, 1, 0.04);
  v.exit_ci_high = Eigen::MatrixXd::Constant(1, 1, 0.06);
  v.exit_steps = Eigen::MatrixXd::Constant(1, 1, 1000);
  return v;
}

TEST(PlotData, VerificationRows) {
  const auto data = plots::verification_chart_data(fake_verification());
  const DataTable& s = table_named(data, "verification.dat");
  EXPECT_EQ(s.columns, (std::vector<std::string>{"x0", "lower_bound", "empirical", "ci_low", "ci_high", "pass"}));
  EXPECT_EQ(s.rows[1], (std::vector<double>{2.0, 0.9, 0.5, 0.35, 0.65, 0}));
  const DataTable& e = table_named(data, "verification_exits.dat");
  EXPECT_EQ(e.rows[0], (std::vector<double>{1, 1, 1, 0.1, 0.05, 0.04, 0.06, 1000}));
}

TEST(PlotData, HeatMapsOnA2dProblem) {
  const PolicyTable& t = small2d();
  const auto data = plots::bound_map_data(t, nullptr);
  const DataTable& b = table_named(data, "bound_map_small2d.dat");
  // 8 × 6 cells in C order with a block break after every 6 cells.
  ASSERT_EQ(b.rows.size(), 48u + 7u);
  size_t cell = 0;
  for (const auto& row : b.rows) {
    if (row.empty()) {
      EXPECT_EQ(cell % 6, 0u);
      continue;
    }
    EXPECT_NEAR(row[0], t.centers(static_cast<Eigen::Index>(cell), 0), 1e-12);
    EXPECT_NEAR(row[1], t.centers(static_cast<Eigen::Index>(cell), 1), 1e-12);
    const InitialDecision d = initial_decision(t, t.centers.row(static_cast<Eigen::Index>(cell)).transpose());
    EXPECT_DOUBLE_EQ(row[2], d.lower_bound);
    ++cell;
  }
  const DataTable& r = table_named(data, "bound_map_small2d_regions.dat");
  ASSERT_EQ(r.rows.size(), 5u + 1u + 5u);  // two closed 4-gons
  EXPECT_EQ(r.rows[0], (std::vector<double>{1, 2, -3}));
  EXPECT_EQ(r.rows[2], (std::vector<double>{1, 4, 0}));
  const auto pol = plots::policy_map_data(t);
  const DataTable& arrows = table_named(pol, "policy_map_small2d_arrows.dat");
  // Arrows at every cell (8 × 6 ≤ 24 per axis) whose bound is positive and that starts in a layer.
  size_t expected = 0;
  for (std::int64_t c = 0; c < t.num_cells(); ++c)
    expected += t.initial_lower_bound[static_cast<size_t>(c)] > 0 && t.initial_layer[static_cast<size_t>(c)] >= 0;
  EXPECT_EQ(arrows.rows.size(), expected);
  const DataTable& layer = table_named(pol, "policy_map_small2d_layer.dat");
  for (const auto& row : layer.rows) {
    if (row.empty()) continue;
    const InitialDecision d = initial_decision(t, Eigen::Vector2d(row[0], row[1]));
    if (d.lower_bound > 0 && d.layer >= 0) {
      EXPECT_EQ(row[2], d.layer + 1);
    } else {
      EXPECT_TRUE(std::isnan(row[2]));
    }
  }
  for (const auto& row : arrows.rows) {
    const InitialDecision d = initial_decision(t, Eigen::Vector2d(row[0], row[1]));
    ASSERT_GE(d.input, 0);
    EXPECT_EQ(row[2], t.inputs(d.input, 0));
    EXPECT_EQ(row[3], t.inputs(d.input, 1));
  }
  EXPECT_THROW(plots::bound_map_data(carpark("carpark1d"), nullptr), Error);
  EXPECT_THROW(plots::bound_chart_data({&t}), Error);
}

TEST(PlotRender, MissingGnuplotIsAClearError) {
  const char* old = std::getenv("MLSR_GNUPLOT");
  const std::string saved = old ? old : "";
  setenv("MLSR_GNUPLOT", "/nonexistent/gnuplot", 1);
  const std::string dir = test::make_temp_dir("nognuplot");
  try {
    plots::render_figure(plots::bound_chart({&carpark("carpark1d")}), dir);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot not found"), std::string::npos) << e.what();
  }
  if (old) setenv("MLSR_GNUPLOT", saved.c_str(), 1);
  else unsetenv("MLSR_GNUPLOT");
  fs::remove_all(dir);
}

bool is_png(const std::string& path) {
  if (!fs::exists(path) || fs::file_size(path) < 1000) return false;
  return test::read_file(path).substr(1, 3) == "PNG";
}

TEST(PlotRender, EveryFigureDrawsANonEmptyPng) {
  if (!plots::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const std::string dir = test::make_temp_dir("render");
  const auto v = fake_verification();
  std::vector<plots::SweepRow> sweep = {{0.1, 1.0, false, 0}, {0.3, 0.2, true, 0.5}, {0.5, 0.0, true, 0.0}};
  plots::PlotInputs in;
  in.policies = {&carpark("carpark1d_layer1"), &carpark("carpark1d"), &small2d()};
  in.verifications = {&v};
  in.sweep = &sweep;
  const auto figures = plots::make_figures(in);
  std::set<std::string> names;
  for (const auto& f : figures) names.insert(f.name);
  for (const char* n : {"bounds", "switching_carpark1d", "switching_small2d", "bound_map_small2d",
                        "policy_map_small2d", "tradeoff", "verification"})
    EXPECT_TRUE(names.count(n)) << n;
  const auto drawn = plots::draw_figures(figures, dir);
  ASSERT_EQ(drawn.size(), figures.size());
  for (const auto& f : drawn) {
    EXPECT_TRUE(is_png(dir + "/" + f.png)) << f.png;
    EXPECT_GT(fs::file_size(dir + "/" + f.svg), 1000u) << f.svg;
    EXPECT_TRUE(fs::exists(dir + "/" + f.script)) << f.script;
    for (const auto& d : f.data) EXPECT_TRUE(fs::exists(dir + "/" + d)) << d;
    EXPECT_FALSE(fs::exists(dir + "/" + f.name + ".log")) << f.name;
  }
  fs::remove_all(dir);
}

TEST(PlotRender, PlotCommandDrawsPngsForPolicyFiles) {
  if (!plots::gnuplot_available()) GTEST_SKIP() << "gnuplot not installed";
  const std::string dir = test::make_temp_dir("plotcmd");
  write_policy_file(dir + "/a.h5", carpark("carpark1d_layer2"));
  write_policy_file(dir + "/b.h5", carpark("carpark1d"));
  test::write_file(dir + "/s.csv", "epsilon,delta\n0.2,0.01\n0.5,0\n");
  const auto p = test::run_mlsr("plot " + dir + "/a.h5 " + dir + "/b.h5 --sweep " + dir + "/s.csv -o " + dir +
                                "/fig --json");
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const auto j = nlohmann::json::parse(p.out);
  ASSERT_GE(j["figures"].size(), 4u);
  for (const auto& f : j["figures"]) EXPECT_TRUE(is_png(dir + "/fig/" + f["png"].get<std::string>())) << f;
  EXPECT_TRUE(is_png(dir + "/fig/bounds.png"));
  EXPECT_TRUE(is_png(dir + "/fig/tradeoff.png"));
  const auto bad = test::run_mlsr("plot " + dir + "/nonexistent.h5 -o " + dir + "/fig2");
  EXPECT_EQ(bad.exit_code, 1);
  fs::remove_all(dir);
}

TEST(RunReport, VerdictLines) {
  const auto v = fake_verification();
  plots::RunRecord r;
  r.table = &carpark("carpark1d");
  r.verification = &v;
  r.problem_path = "experiments/carpark1d.toml";
  const std::string report = plots::run_report({r}, {}, {});
  EXPECT_NE(report.find("\nVerification: FAIL ("), std::string::npos) << report;
  EXPECT_NE(report.find("1 bound(s) above the interval)"), std::string::npos) << report;
  char row[128];
  std::snprintf(row, sizeof row, "| 1 | %.4g | %.4g |", r.table->delta(0, 0), r.table->delta(0, 1));
  EXPECT_NE(report.find(row), std::string::npos) << row << "\n" << report;  // the δ table, row 1
  plots::RunRecord none = r;
  none.verification = nullptr;
  EXPECT_NE(plots::run_report({none}, {}, {}).find("Verification: not run"), std::string::npos);
}

}  // namespace
}  // namespace mlsr
