// `mlsr quantify`: not built yet; says so and exits 1.
#include <iostream>

#include "cli/commands.hpp"

namespace mlsr::cli {

void add_quantify_command(CLI::App& app, int& exit_code) {
  auto* sub = app.add_subcommand("quantify", "(not built yet)");
  sub->allow_extras();
  sub->callback([&exit_code] {
    std::cerr << "mlsr: 'quantify' is not built yet\n";
    exit_code = 1;
  });
}

}  // namespace mlsr::cli
