// The hand-off files are input: a corpus of damaged and foreign POLICY.h5 and
// VERIFY.h5 files (truncated, not HDF5, foreign HDF5, wrong format attribute,
// missing group or dataset, wrong shape, wrong type, NaN, probabilities and indices
// out of range), made here with the HDF5 C API and, when python3-h5py is installed,
// by h5py (tests/support/damage_with_h5py.py), through `mlsr query`, `mlsr verify` and
// `mlsr plot`: each exits 1 and names the dataset and what was expected — never exit
// 3, a crash or an out-of-bounds read (the sanitizer build runs these too). The
// undamaged files and an h5py rewrite of them (chunked, compressed, no seal) are accepted.
// The edited files are sealed again (seal_hdf5_file), so that these cases reach the
// validation behind the seal; the seal itself is checked at the end of this file and
// by the random corpus (test_damage_corpus.cpp).
#include <gtest/gtest.h>

#include <hdf5.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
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

// The good files, made once: a small 1-D car park policy and its measurements.
struct Corpus {
  std::string dir, policy, verify;
};

const Corpus& corpus() {
  static const Corpus c = [] {
    Corpus k;
    k.dir = test::make_temp_dir("damaged_files");
    Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
    const Synthesis s = synthesize(p);
    const PolicyTable t = make_policy_table(s);
    k.policy = k.dir + "/good.policy.h5";
    write_policy_file(k.policy, t);
    VerifyOptions o = default_verify_options(t);
    o.samples = 20;
    o.horizon = 60;
    o.every = 8;
    k.verify = k.dir + "/good.verify.h5";
    write_verify_file(k.verify, t, verify_policy(t, o));
    return k;
  }();
  return c;
}

// --- damaging with the HDF5 C API -------------------------------------------------

void edit(const std::string& path, const std::function<void(hid_t)>& change) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0) << path;
  change(f);
  H5Fclose(f);
  seal_hdf5_file(path);
}

void remove_object(hid_t f, const std::string& name) { ASSERT_GE(H5Ldelete(f, name.c_str(), H5P_DEFAULT), 0) << name; }

std::vector<hsize_t> dims_of(hid_t f, const std::string& name) {
  const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  std::vector<hsize_t> dims(static_cast<size_t>(H5Sget_simple_extent_ndims(s)));
  H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  H5Sclose(s);
  H5Dclose(d);
  return dims;
}

template <typename T>
void replace(hid_t f, const std::string& name, const std::vector<hsize_t>& dims, const std::vector<T>& data, hid_t type) {
  if (H5Lexists(f, name.c_str(), H5P_DEFAULT) > 0) remove_object(f, name);
  const hid_t s = dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t d = H5Dcreate2(f, name.c_str(), type, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  if (!data.empty()) H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data());
  H5Dclose(d);
  H5Sclose(s);
}

std::vector<double> read_doubles(hid_t f, const std::string& name) {
  size_t count = 1;
  for (auto d : dims_of(f, name)) count *= d;
  std::vector<double> v(count);
  const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Dclose(d);
  return v;
}

// Sets entry `at` of a numeric dataset (in its own type) to `value`.
void set_entry(hid_t f, const std::string& name, size_t at, double value) {
  std::vector<double> v = read_doubles(f, name);
  v.at(at) = value;
  const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Dclose(d);
}

void set_string_attribute(hid_t f, const std::string& name, const std::string& value) {
  if (H5Aexists(f, name.c_str()) > 0) H5Adelete(f, name.c_str());
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  const hid_t s = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(f, name.c_str(), type, s, H5P_DEFAULT, H5P_DEFAULT);
  const char* text = value.c_str();
  H5Awrite(a, type, &text);
  H5Aclose(a);
  H5Sclose(s);
  H5Tclose(type);
}

struct Damage {
  std::string name;
  std::function<void(const std::string& path)> make;  // path holds a copy of the good file
  std::string expected;  // a part of the message: the dataset and what was expected
};

void truncate_to(const std::string& path, double fraction) {
  const auto size = fs::file_size(path);
  fs::resize_file(path, static_cast<std::uintmax_t>(static_cast<double>(size) * fraction));
}

std::vector<Damage> policy_damages() {
  auto hdf5 = [](std::function<void(hid_t)> change) {
    return [change](const std::string& path) { edit(path, change); };
  };
  return {
      {"truncated", [](const std::string& p) { truncate_to(p, 0.6); }, "is damaged: it has"},
      {"not_hdf5", [](const std::string& p) { test::write_file(p, "this is a text file, not HDF5\n"); }, "as HDF5"},
      {"foreign_hdf5",
       [](const std::string& p) {
         const hid_t f = H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
         replace<double>(f, "/data", {3}, {1, 2, 3}, H5T_NATIVE_DOUBLE);
         H5Fclose(f);
       },
       "no root attribute 'format'; expected 'mlsr-policy-1'"},
      {"verify_file_as_policy", [](const std::string& p) { fs::copy_file(corpus().verify, p, fs::copy_options::overwrite_existing); },
       "'format' is 'mlsr-verify-1'; expected 'mlsr-policy-1'"},
      {"old_format", hdf5([](hid_t f) { set_string_attribute(f, "format", "mlsr-policy-0"); }),
       "'format' is 'mlsr-policy-0'; expected 'mlsr-policy-1'"},
      {"missing_format", hdf5([](hid_t f) { H5Adelete(f, "format"); }), "no root attribute 'format'"},
      {"missing_group", hdf5([](hid_t f) { remove_object(f, "/layers"); }), "/layers/epsilon is missing"},
      {"missing_dataset", hdf5([](hid_t f) { remove_object(f, "/policy/input"); }), "/policy/input is missing"},
      {"centers_wrong_shape",
       hdf5([](hid_t f) { replace<double>(f, "/grid/centers", {199, 1}, std::vector<double>(199, 0.0), H5T_NATIVE_DOUBLE); }),
       "/grid/centers has shape (199, 1); expected shape (cells, n) = (200, 1)"},
      {"cells_disagree_with_inside", hdf5([](hid_t f) { set_entry(f, "/grid/cells", 0, 201); }),
       "/grid/inside has shape (200); expected shape (cells) = (201)"},
      {"input_wrong_type",
       hdf5([](hid_t f) {
         const auto dims = dims_of(f, "/policy/input");
         replace<double>(f, "/policy/input", dims, std::vector<double>(dims[0] * dims[1] * dims[2], 0.0), H5T_NATIVE_DOUBLE);
       }),
       "/policy/input holds floating-point data; expected integer data"},
      {"value_nan", hdf5([](hid_t f) { set_entry(f, "/policy/value", 17, std::nan("")); }),
       "/policy/value holds nan at flat index 17; expected numbers in [0, 1]"},
      {"value_above_one", hdf5([](hid_t f) { set_entry(f, "/policy/value", 3, 1.5); }),
       "/policy/value holds 1.5 at flat index 3; expected numbers in [0, 1]"},
      {"gap_negative", hdf5([](hid_t f) { set_entry(f, "/convergence/gap", 0, -0.5); }),
       "/convergence/gap is -0.5"},
      {"gap_above_one", hdf5([](hid_t f) { set_entry(f, "/convergence/gap", 0, 2.0); }), "/convergence/gap"},
      {"bound_negative", hdf5([](hid_t f) { set_entry(f, "/result/initial_lower_bound", 5, -0.25); }),
       "/result/initial_lower_bound holds -0.25"},
      {"horizon_value_nan", hdf5([](hid_t f) { set_entry(f, "/policy/horizon_value", 4, std::nan("")); }),
       "/policy/horizon_value holds nan at flat index 4"},
      {"horizon_bound_above_bound", hdf5([](hid_t f) { set_entry(f, "/result/initial_horizon_bound", 5, 1.0); }),
       "/result/initial_horizon_bound is 1.000000 at cell 5, above /result/initial_lower_bound there"},
      {"horizon_sweeps_above_horizon", hdf5([](hid_t f) { set_entry(f, "/result/horizon_sweeps", 0, 1e6); }),
       "/result/horizon_sweeps is 1000000; expected an integer in [0, 2000]"},
      {"horizon_zero", hdf5([](hid_t f) { set_entry(f, "/result/horizon", 0, 0); }), "/result/horizon is 0"},
      {"input_index_out_of_range", hdf5([](hid_t f) { set_entry(f, "/policy/input", 9, 7); }),
       "/policy/input holds 7 at flat index 9; expected integers in [-1, 6]"},
      {"next_layer_out_of_range", hdf5([](hid_t f) { set_entry(f, "/policy/next_layer", 2, 2); }),
       "/policy/next_layer holds 2 at flat index 2; expected integers in [-1, 1]"},
      {"transition_out_of_range", hdf5([](hid_t f) { set_entry(f, "/dfa/transitions", 0, 1000); }),
       "/dfa/transitions holds 1000"},
      {"initial_state_out_of_range", hdf5([](hid_t f) { set_entry(f, "/dfa/initial", 0, -1); }), "/dfa/initial is -1"},
      {"inside_not_a_flag", hdf5([](hid_t f) { set_entry(f, "/grid/inside", 4, 2); }), "/grid/inside holds 2"},
      {"width_zero", hdf5([](hid_t f) { set_entry(f, "/grid/widths", 0, 0.0); }), "/grid/widths holds 0"},
      {"noise_infinite", hdf5([](hid_t f) { set_entry(f, "/model/noise_std", 0, std::numeric_limits<double>::infinity()); }),
       "/model/noise_std holds inf"},
      {"D_not_positive_definite", hdf5([](hid_t f) { set_entry(f, "/layers/D", 0, -1.0); }),
       "/layers/D is not symmetric positive definite; expected D ≻ 0 with CᵀC ⪯ D"},
      {"D_below_output_condition", hdf5([](hid_t f) { set_entry(f, "/layers/D", 0, 0.5); }),
       "/layers/D violates CᵀC ⪯ D (the largest eigenvalue of (CᵀC, D) is 2.0"},
      {"lambda_negative", hdf5([](hid_t f) { set_entry(f, "/layers/lambda", 0, -0.1); }), "/layers/lambda holds -0.1"},
      {"lambda_above_alpha_squared", hdf5([](hid_t f) { set_entry(f, "/layers/lambda", 1, 0.5); }),
       "/layers/lambda holds 0.500000 at (0, 1); expected λ_ij in [0, (ε_j/ε_i)²]"},
      {"epsilon_not_decreasing", hdf5([](hid_t f) { set_entry(f, "/layers/epsilon", 1, 0.6); }),
       "/layers/epsilon is not strictly decreasing at index 1"},
      {"delta_wrong_shape",
       hdf5([](hid_t f) { replace<double>(f, "/layers/delta", {2, 3}, std::vector<double>(6, 0.1), H5T_NATIVE_DOUBLE); }),
       "/layers/delta has shape (2, 3); expected shape (L, L) = (2, 2)"},
      {"region_names_differ_from_atoms",
       hdf5([](hid_t f) {
         remove_object(f, "/regions/names");
         const hid_t type = H5Tcopy(H5T_C_S1);
         H5Tset_size(type, H5T_VARIABLE);
         const hsize_t n = 2;
         const hid_t s = H5Screate_simple(1, &n, nullptr);
         const hid_t d = H5Dcreate2(f, "/regions/names", type, s, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
         const char* names[2] = {"p2", "p1"};
         H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, names);
         H5Dclose(d);
         H5Sclose(s);
         H5Tclose(type);
       }),
       "/regions/names lists 'p2' at position 0; expected the atom 'p1'"},
      {"scalar_as_vector",
       hdf5([](hid_t f) { replace<std::int64_t>(f, "/verify/samples", {2}, {5, 5}, H5T_NATIVE_INT64); }),
       "/verify/samples has shape (2); expected a scalar"},
  };
}

std::vector<Damage> verify_damages() {
  auto hdf5 = [](std::function<void(hid_t)> change) {
    return [change](const std::string& path) { edit(path, change); };
  };
  return {
      {"truncated", [](const std::string& p) { truncate_to(p, 0.5); }, "is damaged: it has"},
      {"not_hdf5", [](const std::string& p) { test::write_file(p, std::string(4096, 'x')); }, "as HDF5"},
      {"policy_as_verify", [](const std::string& p) { fs::copy_file(corpus().policy, p, fs::copy_options::overwrite_existing); },
       "'format' is 'mlsr-policy-1'; expected 'mlsr-verify-1'"},
      {"missing_group", hdf5([](hid_t f) { remove_object(f, "/exits"); }), "/exits/delta is missing"},
      {"bound_wrong_shape",
       hdf5([](hid_t f) { replace<double>(f, "/initial_states/lower_bound", {2}, {0.5, 0.5}, H5T_NATIVE_DOUBLE); }),
       "/initial_states/lower_bound has shape (2); expected shape (m) = (25)"},
      {"empirical_nan", hdf5([](hid_t f) { set_entry(f, "/initial_states/empirical", 1, std::nan("")); }),
       "/initial_states/empirical holds nan"},
      {"checked_bound_nan", hdf5([](hid_t f) { set_entry(f, "/initial_states/checked_bound", 1, std::nan("")); }),
       "/initial_states/checked_bound holds nan"},
      {"horizon_bound_above_one", hdf5([](hid_t f) { set_entry(f, "/initial_states/horizon_bound", 2, 2.0); }),
       "/initial_states/horizon_bound holds 2"},
      {"trajectory_start_out_of_range", hdf5([](hid_t f) { set_entry(f, "/trajectories/initial_state", 0, 25); }),
       "/trajectories/initial_state holds 25 at flat index 0; expected integers in [0, 24]"},
      {"trajectory_too_long", hdf5([](hid_t f) { set_entry(f, "/trajectories/length", 0, 1e6); }),
       "/trajectories/length holds 1000000"},
      {"outcome_out_of_range", hdf5([](hid_t f) { set_entry(f, "/trajectories/outcome", 1, 5); }),
       "/trajectories/outcome holds 5"},
      {"layer_wrong_type",
       hdf5([](hid_t f) {
         const auto dims = dims_of(f, "/trajectories/layer");
         replace<double>(f, "/trajectories/layer", dims, std::vector<double>(dims[0] * dims[1], 0.0), H5T_NATIVE_DOUBLE);
       }),
       "/trajectories/layer holds floating-point data; expected integer data"},
      {"trajectory_nan_within_length", hdf5([](hid_t f) { set_entry(f, "/trajectories/x", 0, std::nan("")); }),
       "/trajectories/x holds nan"},
      {"count_without_trajectories", hdf5([](hid_t f) { remove_object(f, "/trajectories/x"); }), "/trajectories/x is missing"},
  };
}

// Exit 1, a message naming the dataset and what was expected, nothing on stdout.
void expect_refused(const test::CommandResult& r, const std::string& command, const std::string& expected) {
  EXPECT_EQ(r.exit_code, 1) << command << "\n" << r.err;
  EXPECT_NE(r.err.find(expected), std::string::npos) << command << ": the message does not say '" << expected << "':\n" << r.err;
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

TEST(DamagedFiles, TheGoodFilesAreAccepted) {
  const Corpus& c = corpus();
  const test::CommandResult q = test::run_mlsr("query " + quoted(c.policy) + " --x0 5.5");
  EXPECT_EQ(q.exit_code, 0) << q.err;
  const test::CommandResult v = test::run_mlsr("verify " + quoted(c.policy) + " --samples 5 --every 10 --horizon 40");
  EXPECT_NE(v.exit_code, 1) << v.err;
  EXPECT_NE(v.exit_code, 3) << v.err;
  const test::CommandResult p = test::run_mlsr("plot " + quoted(c.policy) + " --verify " + quoted(c.verify) + " --no-svg -o " +
                                               quoted(c.dir + "/good_plots"));
  EXPECT_EQ(p.exit_code, 0) << p.err;
}

TEST(DamagedFiles, DamagedPoliciesAreRefusedByQueryVerifyAndPlot) {
  const Corpus& c = corpus();
  int cases = 0;
  for (const Damage& d : policy_damages()) {
    SCOPED_TRACE(d.name);
    const std::string path = c.dir + "/" + d.name + ".policy.h5";
    fs::copy_file(c.policy, path, fs::copy_options::overwrite_existing);
    d.make(path);
    for (const std::string& command : {"query " + quoted(path) + " --x0 5.5", "verify " + quoted(path) + " --samples 5",
                                       "plot " + quoted(path) + " --no-svg -o " + quoted(c.dir + "/plots_" + d.name)})
      expect_refused(test::run_mlsr(command), command, d.expected);
    // The library call says the same (the CLI adds nothing but the exit code).
    try {
      (void)read_policy_file(path);
      ADD_FAILURE() << "read_policy_file accepted " << d.name;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::bad_input) << e.what();
    }
    ++cases;
  }
  EXPECT_GE(cases, 20);
}

TEST(DamagedFiles, DamagedVerifyFilesAreRefusedByPlot) {
  const Corpus& c = corpus();
  for (const Damage& d : verify_damages()) {
    SCOPED_TRACE(d.name);
    const std::string path = c.dir + "/" + d.name + ".verify.h5";
    fs::copy_file(c.verify, path, fs::copy_options::overwrite_existing);
    d.make(path);
    const std::string command =
        "plot " + quoted(c.policy) + " --verify " + quoted(path) + " --no-svg -o " + quoted(c.dir + "/vplots_" + d.name);
    expect_refused(test::run_mlsr(command), command, d.expected);
  }
}

// The same corpus idea with files written by h5py, the way users and other tools write them.
// The Debian package python3-h5py serves /usr/bin/python3, which need not be the
// python3 first on PATH: the first of the two that imports h5py, or "".
std::string python_with_h5py() {
  for (const std::string python : {"python3", "/usr/bin/python3"})
    if (std::system((python + " -c 'import h5py' >/dev/null 2>&1").c_str()) == 0) return python;
  return "";
}

TEST(DamagedFiles, FilesWrittenByH5py) {
  const std::string python = python_with_h5py();
  if (python.empty())
    GTEST_SKIP() << "python3-h5py is not installed (scripts/install-deps.sh installs it): the h5py corpus is not checked";
  const Corpus& c = corpus();
  const std::string out = c.dir + "/h5py";
  fs::create_directories(out);
  const std::string script = test::source_path("tests/support/damage_with_h5py.py");
  const std::string command = python + " " + quoted(script) + " " + quoted(c.policy) + " " + quoted(c.verify) + " " + quoted(out);
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  // h5py kept the seal's user block of the damaged copies but not their digest: seal them again.
  for (const auto& entry : fs::directory_iterator(out))
    if (entry.path().filename().string().rfind("rewritten.", 0) != 0) seal_hdf5_file(entry.path().string());

  // An h5py rewrite of the good files (every dataset chunked and compressed) is accepted.
  EXPECT_EQ(test::run_mlsr("query " + quoted(out + "/rewritten.policy.h5") + " --x0 5.5").exit_code, 0);
  const test::CommandResult good = test::run_mlsr("plot " + quoted(out + "/rewritten.policy.h5") + " --verify " +
                                                  quoted(out + "/rewritten.verify.h5") + " --no-svg -o " + quoted(out + "/plots"));
  EXPECT_EQ(good.exit_code, 0) << good.err;

  const std::vector<std::pair<std::string, std::string>> policies = {
      {"delta_wrong_shape", "/layers/delta has shape (3, 3); expected shape (L, L) = (2, 2)"},
      {"cells_as_float", "/grid/cells holds floating-point data; expected integer data"},
      {"bound_nan", "/result/initial_lower_bound holds nan"},
      {"ap_as_numbers", "/dfa/ap holds integer data; expected string data"},
      {"inside_as_bool", "/grid/inside holds non-numeric data; expected integer data"},
      {"missing_dfa", "/dfa/ap is missing"},
      {"foreign", "'format' is 'something-else-2'; expected 'mlsr-policy-1'"},
      {"value_wrong_rank", "/policy/value has shape (2, 600); expected shape (L, Q, cells) = (2, 3, 200)"},
      {"input_int64_overflow", "/policy/input holds 4294967296"},
  };
  for (const auto& [name, expected] : policies) {
    SCOPED_TRACE(name);
    const std::string path = quoted(out + "/" + name + ".policy.h5");
    for (const std::string& cmd : {"query " + path + " --x0 5.5", "verify " + path + " --samples 5",
                                   "plot " + path + " --no-svg -o " + quoted(out + "/p_" + name)})
      expect_refused(test::run_mlsr(cmd), cmd, expected);
  }
  const std::vector<std::pair<std::string, std::string>> verifies = {
      {"outcome_out_of_range", "/trajectories/outcome holds 99"},
      {"ci_wrong_shape", "/initial_states/ci_high has shape (25, 1); expected shape (m) = (25)"},
      {"missing_exits", "/exits/delta is missing"},
  };
  for (const auto& [name, expected] : verifies) {
    SCOPED_TRACE(name);
    const std::string cmd = "plot " + quoted(c.policy) + " --verify " + quoted(out + "/" + name + ".verify.h5") +
                            " --no-svg -o " + quoted(out + "/v_" + name);
    expect_refused(test::run_mlsr(cmd), cmd, expected);
  }
}

// --- the seal and the format (common/files/hdf5_seal.hpp, docs/policy-format.md) ------------

std::string field_of_seal(const std::string& path, const std::string& key) {
  const std::string head = test::read_file(path).substr(0, 512);
  const auto at = head.find("\n" + key + " ");
  if (at == std::string::npos) return "";
  const auto start = at + key.size() + 2;
  return head.substr(start, head.find('\n', start) - start);
}

TEST(DamagedFiles, TheSealIsTheSha256AndLengthOfTheFileAfterItsUserBlock) {
  for (const std::string& path : {corpus().policy, corpus().verify}) {
    SCOPED_TRACE(path);
    // Independent truth: coreutils' sha256sum of the bytes after the 512-byte block.
    const test::CommandResult r = test::run_command("(tail -c +513 " + quoted(path) + " | sha256sum)");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(field_of_seal(path, "sha256"), r.out.substr(0, 64));
    EXPECT_EQ(field_of_seal(path, "bytes"), std::to_string(fs::file_size(path)));
    EXPECT_EQ(test::read_file(path).rfind("mlsr-seal 1\n", 0), 0u);
  }
}

TEST(DamagedFiles, TheWriterUsesTheChecksummedFormatFixedStringsAndFletcher32) {
  const hid_t f = H5Fopen(corpus().policy.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  // Superblock version 2 or 3 (the 1.10 format): the one with checksums.
  H5F_info2_t info;
  ASSERT_GE(H5Fget_info2(f, &info), 0);
  EXPECT_GE(info.super.version, 2u);
  const hid_t fcpl = H5Fget_create_plist(f);
  hsize_t userblock = 0;
  H5Pget_userblock(fcpl, &userblock);
  H5Pclose(fcpl);
  EXPECT_EQ(userblock, 512u);
  for (const char* name : {"/policy/value", "/policy/input", "/grid/centers", "/dfa/ap"}) {
    SCOPED_TRACE(name);
    const hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    const hid_t dcpl = H5Dget_create_plist(d);
    unsigned flags = 0, config = 0;
    size_t nelmts = 0;
    EXPECT_GE(H5Pget_filter_by_id2(dcpl, H5Z_FILTER_FLETCHER32, &flags, &nelmts, nullptr, 0, nullptr, &config), 0);
    H5Pclose(dcpl);
    H5Dclose(d);
  }
  const hid_t ap = H5Dopen2(f, "/dfa/ap", H5P_DEFAULT);
  const hid_t ap_type = H5Dget_type(ap);
  EXPECT_EQ(H5Tis_variable_str(ap_type), 0);
  H5Tclose(ap_type);
  H5Dclose(ap);
  const hid_t a = H5Aopen(f, "problem", H5P_DEFAULT);
  const hid_t a_type = H5Aget_type(a);
  EXPECT_EQ(H5Tis_variable_str(a_type), 0);
  H5Tclose(a_type);
  H5Aclose(a);
  H5Fclose(f);
}

TEST(DamagedFiles, OneChangedByteIsRefusedAsDamagedNamingTheFile) {
  const Corpus& c = corpus();
  const std::string body = c.dir + "/one_byte_body.policy.h5", seal = c.dir + "/one_byte_seal.policy.h5";
  for (const std::string& p : {body, seal}) fs::copy_file(c.policy, p, fs::copy_options::overwrite_existing);
  auto flip = [](const std::string& p, std::uintmax_t at) {
    std::string bytes = test::read_file(p);
    bytes[at] = static_cast<char>(bytes[at] ^ 0x10);
    test::write_file(p, bytes);
  };
  flip(body, fs::file_size(body) / 2);
  flip(seal, 20);  // inside the digest's hex digits
  const test::CommandResult b = test::run_mlsr("query " + quoted(body) + " --x0 5.5");
  EXPECT_EQ(b.exit_code, 1);
  EXPECT_NE(b.err.find("'" + body + "' is damaged: its SHA-256 digest does not match"), std::string::npos) << b.err;
  const test::CommandResult s = test::run_mlsr("verify " + quoted(seal) + " --samples 5");
  EXPECT_EQ(s.exit_code, 1);
  EXPECT_NE(s.err.find("'" + seal + "' is damaged"), std::string::npos) << s.err;
  try {
    (void)read_policy_file(body);
    ADD_FAILURE() << "read_policy_file accepted a changed file";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::bad_input);
  }
}

TEST(DamagedFiles, H5pyReadsTheSealedFiles) {
  const std::string python = python_with_h5py();
  if (python.empty()) GTEST_SKIP() << "python3-h5py is not installed (scripts/install-deps.sh installs it)";
  const PolicyTable t = read_policy_file(corpus().policy);
  const std::string script =
      "import h5py, sys\n"
      "with h5py.File(sys.argv[1], 'r') as f:\n"
      "    print(f.attrs['format'].decode(), f['/dfa/ap'].asstr()[0], repr(float(f['/result/initial_lower_bound'][7])))\n"
      "with h5py.File(sys.argv[2], 'r') as f:\n"
      "    print(f.attrs['format'].decode(), f['/initial_states/outcome_names'].asstr()[0])\n";
  const std::string file = corpus().dir + "/read_sealed.py";
  test::write_file(file, script);
  const test::CommandResult r = test::run_command(python + " " + quoted(file) + " " + quoted(corpus().policy) + " " + quoted(corpus().verify));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ostringstream bound;
  bound.precision(17);
  bound << t.initial_lower_bound[7];
  EXPECT_NE(r.out.find("mlsr-policy-1 " + t.dfa.ap[0] + " "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("mlsr-verify-1 accepted"), std::string::npos) << r.out;
  // The same double, printed by Python's shortest round-trip repr and by C++ at 17 digits.
  EXPECT_DOUBLE_EQ(std::stod(r.out.substr(r.out.find(' ', r.out.find(' ') + 1) + 1)), t.initial_lower_bound[7]) << bound.str();
}

}  // namespace
}  // namespace mlsr
