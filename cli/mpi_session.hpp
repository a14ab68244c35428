// MPI for the distributed commands (docs/distributed.md), in the CLI only: the library
// sees a Communicator (common/core/communicator.hpp).
//
// MPI starts only when the process was launched by mpirun (Open MPI's, or a PMI/PMIx
// launcher: the environment says so), so a plain `mlsr …` never touches MPI and prints
// nothing of it. communicator() is nullptr then (and in a build without MPI). An error on
// one rank of a distributed run ends all of them (abort_all: MPI_Abort with exit code 1
// after the message), so no rank waits forever in a collective and only rank 0 writes.
#pragma once

#include <memory>
#include <string>

#include "common/core/communicator.hpp"

namespace mlsr::cli {

// Called by main before parsing and after the command (finalize). In a build without MPI,
// start_mpi throws Error when started by mpirun with more than one process.
void start_mpi(int& argc, char**& argv);
void finish_mpi();
// nullptr unless running under mpirun (with any number of ranks, 1 included).
Communicator* communicator();
// Rank 0 in a distributed run, else true.
bool is_root();
// Distributed run: prints nothing more and aborts every rank with `code`; else returns.
void abort_all(int code);
// Rank 0's `text` on every rank (collective; returns `text` itself outside a distributed run).
// The other ranks wait without spinning (a poll every 10 ms), so a long computation of rank 0
// before the call (a layer search) keeps the cores; an error there ends them (abort_all).
std::string broadcast_from_root(const std::string& text);

}  // namespace mlsr::cli
