// mlsr: the one executable. Dispatches to the subcommands of SPEC §11 and maps
// errors to exit codes: 1 bad input or usage, 3 internal error. Under mpirun
// (cli/mpi_session.hpp) only synth, verify and info run; an error on any rank is
// printed by that rank and aborts all ranks (MPI_Abort, exit code 1).
#include <chrono>
#include <csignal>
#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

#include "cli/commands.hpp"
#include "cli/mpi_session.hpp"
#include "common/core/error.hpp"
#include "mlsr/version.hpp"

namespace {

int fail(const std::string& message, int code) {
  mlsr::Communicator* comm = mlsr::cli::communicator();
  if (comm && comm->size() > 1) {
    // An error every rank meets (a bad problem file) is printed once: rank 0 prints and
    // aborts at once, the others wait a moment first and are normally ended by that abort;
    // an error of one rank alone is printed by that rank after the wait.
    if (comm->rank() != 0) std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    // One write: mpirun forwards each write of a rank as it comes, and its abort banner must not
    // land inside the line (std::cerr writes each << on its own).
    const std::string line =
        "mlsr (process " + std::to_string(comm->rank()) + " of " + std::to_string(comm->size()) + "): " + message + "\n";
    std::fwrite(line.data(), 1, line.size(), stderr);
    std::fflush(stderr);
    mlsr::cli::abort_all(1);
  }
  std::cerr << "mlsr: " << message << "\n";
  return code;
}

int run(int argc, char** argv) {
  CLI::App app{"mlsr: provably correct control of linear stochastic systems with "
               "multi-layered simulation relations"};
  app.set_version_flag("--version", mlsr::version_string);
  app.require_subcommand(1);
  int exit_code = 0;
  mlsr::cli::add_info_command(app, exit_code);
  mlsr::cli::add_dfa_command(app, exit_code);
  mlsr::cli::add_quantify_command(app, exit_code);
  mlsr::cli::add_synth_command(app, exit_code);
  mlsr::cli::add_query_command(app, exit_code);
  mlsr::cli::add_verify_command(app, exit_code);
  mlsr::cli::add_plot_command(app, exit_code);
  mlsr::cli::add_run_command(app, exit_code);
  mlsr::cli::add_tune_command(app, exit_code);
  mlsr::Communicator* comm = mlsr::cli::communicator();
  if (comm && comm->size() > 1) {
    for (CLI::App* sub : app.get_subcommands({}))
      if (sub->get_name() != "synth" && sub->get_name() != "verify" && sub->get_name() != "info")
        sub->preparse_callback([name = sub->get_name()](std::size_t) {
          throw mlsr::Error("`mlsr " + name + "` runs in one process; under mpirun only synth, verify and info run");
        });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0. A usage error is the same on every
    // rank: each returns 1 (only rank 0 prints), no abort needed.
    std::ostringstream quiet;
    const int code = mlsr::cli::is_root() ? app.exit(e) : app.exit(e, quiet, quiet);
    return code == 0 ? 0 : 1;
  } catch (const mlsr::Error& e) {
    return fail(e.what(), e.kind() == mlsr::ErrorKind::bad_input ? 1 : 3);
  } catch (const std::exception& e) {
    return fail(std::string("internal error: ") + e.what(), 3);
  }
  std::fflush(stdout);
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  // A write beyond the file-size limit (ulimit -f) fails with EFBIG instead of killing the
  // process (SIGXFSZ's default), so the writer reports it and removes its temporary file
  // (common/files/hdf5_io.hpp, AtomicFile): exit 1 and nothing partial, as for a full disk.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    mlsr::cli::start_mpi(argc, argv);
  } catch (const mlsr::Error& e) {
    std::cerr << "mlsr: " << e.what() << "\n";
    return 1;
  }
  const int code = run(argc, argv);
  mlsr::cli::finish_mpi();
  return code;
}
