// `mlsr run`: not built yet; says so and exits 1.
#include <iostream>

#include "cli/commands.hpp"

namespace mlsr::cli {

void add_run_command(CLI::App& app, int& exit_code) {
  auto* sub = app.add_subcommand("run", "(not built yet)");
  sub->allow_extras();
  sub->callback([&exit_code] {
    std::cerr << "mlsr: 'run' is not built yet\n";
    exit_code = 1;
  });
}

}  // namespace mlsr::cli
