// A write that fails (issue #36): a file-size limit (`ulimit -f` in a bash subshell; mlsr
// ignores SIGXFSZ so the write returns EFBIG), a read-only folder or a missing one. Each
// command exits 1 with a message naming the file and the system's reason and leaves no file
// behind (no temporary, no partial output); a file already at the path stays as it was.
// HDF5 files (policy, verification, checkpoint) are built in memory and written out by mlsr
// (common/files/hdf5_io.hpp): HDF5 1.10 crashed (SIGSEGV in H5F__close) when one of its own
// writes hit the limit in the middle of the datasets.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

#include "support/test_support.hpp"

namespace fs = std::filesystem;
using mlsr::test::make_temp_dir;
using mlsr::test::mlsr_binary;
using mlsr::test::run_command;
using mlsr::test::run_mlsr;
using mlsr::test::source_path;

namespace {

std::string quoted(const std::string& path) {
  std::string q = "'";  // appended, not "'" + path (GCC 12's -Wrestrict false positive)
  q += path;
  q += "'";
  return q;
}

std::string carpark() { return quoted(source_path("experiments/carpark1d.toml")); }

// `mlsr ARGS` in a bash subshell whose file-size limit is `blocks` KiB.
mlsr::test::CommandResult run_limited(int blocks, const std::string& arguments) {
  return run_command("bash -c \"ulimit -f " + std::to_string(blocks) + "; exec '" + mlsr_binary() + "' " +
                     arguments + "\"");
}

std::size_t entries(const std::string& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

// A folder nobody may write into, root included: mode 0555, and as root immutable (chattr +i,
// which root's override of the mode bits does not pass). writable() says when neither took.
struct ReadOnlyFolder {
  std::string path;
  explicit ReadOnlyFolder(const std::string& tag) : path(make_temp_dir(tag)) {
    fs::permissions(path, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                              fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
    if (geteuid() == 0) run_command("chattr +i '" + path + "'");
  }
  ~ReadOnlyFolder() {
    if (geteuid() == 0) run_command("chattr -i '" + path + "'");
    fs::permissions(path, fs::perms::owner_all);
    fs::remove_all(path);
  }
  bool writable() const { return run_command("touch '" + path + "/probe'").exit_code == 0; }
};

}  // namespace

TEST(FailingWrites, SynthIntoAFileSizeLimitExitsOneAndLeavesNothing) {
  const std::string dir = make_temp_dir("failing_writes_limit");
  const std::string out = dir + "/policy.h5";
  // The car park's policy file is ~64 KiB: 1 KiB ends in its superblock, 16 and 40 KiB in the
  // middle of the datasets, 63 KiB in the last ones.
  for (const int limit : {1, 16, 40, 63}) {
    const auto r = run_limited(limit, "synth " + carpark() + " -o '" + out + "'");
    EXPECT_EQ(r.exit_code, 1) << "ulimit -f " << limit << ": " << r.err;
    EXPECT_NE(r.err.find("cannot write '" + out + "': File too large"), std::string::npos) << r.err;
    EXPECT_EQ(entries(dir), 0u) << "a partial or temporary file was left in " << dir << " at ulimit -f " << limit;
  }
  // Without the limit the same command writes the file.
  const auto ok = run_mlsr("synth " + carpark() + " -o '" + out + "'");
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(fs::exists(out));
  fs::remove_all(dir);
}

TEST(FailingWrites, AFailedWriteLeavesTheEarlierFileAsItWas) {
  const std::string dir = make_temp_dir("failing_writes_keep");
  const std::string out = dir + "/policy.h5";
  ASSERT_EQ(run_mlsr("synth " + carpark() + " -o '" + out + "'").exit_code, 0);
  const std::string before = mlsr::test::read_file(out);
  const auto r = run_limited(16, "synth " + carpark() + " -o '" + out + "'");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(mlsr::test::read_file(out), before);
  EXPECT_EQ(entries(dir), 1u);
  // verify -o into the limit: the same (the verification file is larger than 1 KiB).
  const std::string verify_out = dir + "/verify.h5";
  const auto v = run_limited(1, "verify '" + out + "' --samples 200 -o '" + verify_out + "'");
  EXPECT_EQ(v.exit_code, 1) << v.err;
  EXPECT_NE(v.err.find("cannot write '" + verify_out + "'"), std::string::npos) << v.err;
  EXPECT_EQ(entries(dir), 1u);
  fs::remove_all(dir);
}

TEST(FailingWrites, ACheckpointIntoAFileSizeLimitExitsOneAndLeavesNothing) {
  const std::string dir = make_temp_dir("failing_writes_checkpoint");
  const std::string out = dir + "/policy.h5";
  const std::string checkpoints = dir + "/state";
  // A checkpoint at every boundary (~40 KiB each): the first one meets the 16 KiB limit.
  const auto r = run_limited(16, "synth " + carpark() + " -o '" + out + "' --checkpoint '" + checkpoints +
                                     "' --checkpoint-every 0");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("cannot write '" + checkpoints + "/dp_state.h5': File too large"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(!fs::exists(checkpoints) || entries(checkpoints) == 0u) << "a partial checkpoint was left";
  fs::remove_all(dir);
}

TEST(FailingWrites, SynthIntoAReadOnlyOrMissingFolderExitsOne) {
  ReadOnlyFolder folder("failing_writes_readonly");
  if (folder.writable()) GTEST_SKIP() << "no folder here is read-only to this user (chattr unavailable?)";
  const std::string out = folder.path + "/policy.h5";
  const auto r = run_mlsr("synth " + carpark() + " -o '" + out + "'");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("cannot write '" + out + "'"), std::string::npos) << r.err;
  EXPECT_TRUE(r.err.find("Permission denied") != std::string::npos ||
              r.err.find("Operation not permitted") != std::string::npos ||
              r.err.find("Read-only file system") != std::string::npos)
      << r.err;
  EXPECT_EQ(entries(folder.path), 0u);

  const std::string missing = make_temp_dir("failing_writes_missing");
  fs::remove_all(missing);
  const auto m = run_mlsr("synth " + carpark() + " -o '" + missing + "/policy.h5'");
  EXPECT_EQ(m.exit_code, 1) << m.err;
  EXPECT_NE(m.err.find("cannot write '" + missing + "/policy.h5'"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("No such file or directory"), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(missing));
}

TEST(FailingWrites, FigureFilesIntoAReadOnlyFolderExitOne) {
  const std::string dir = make_temp_dir("failing_writes_figures");
  const std::string policy = dir + "/policy.h5";
  ASSERT_EQ(run_mlsr("synth " + carpark() + " -o '" + policy + "'").exit_code, 0);
  ReadOnlyFolder folder("failing_writes_figures_ro");
  if (folder.writable()) GTEST_SKIP() << "no folder here is read-only to this user (chattr unavailable?)";
  const auto r = run_mlsr("plot '" + policy + "' -o '" + folder.path + "'");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("cannot write '" + folder.path + "/"), std::string::npos) << r.err;
  EXPECT_EQ(entries(folder.path), 0u);
  fs::remove_all(dir);
}
