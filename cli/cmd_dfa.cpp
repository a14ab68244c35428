// `mlsr dfa FORMULA [--ap a,b,…] [--dot] [--json]`: the minimised DFA of an scLTL
// formula (SPEC §4, §11). Without --ap the AP is the formula's atoms sorted by
// name. Default output is a readable table; --dot prints Graphviz, --json one
// JSON object (SPEC §11 names). Bad input throws mlsr::Error (exit 1 in main).
#include <algorithm>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "common/logic/dfa.hpp"
#include "common/core/error.hpp"
#include "common/logic/formula.hpp"

namespace mlsr::cli {
namespace {

std::vector<std::string> split_ap(const std::string& text) {
  std::vector<std::string> names;
  if (text.find_first_not_of(" \t") == std::string::npos) return names;  // --ap "" = no atoms
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto first = item.find_first_not_of(" \t");
    const auto last = item.find_last_not_of(" \t");
    if (first == std::string::npos)
      throw Error("--ap \"" + text + "\": empty name in the comma-separated list");
    names.push_back(item.substr(first, last - first + 1));
  }
  if (!text.empty() && text.back() == ',')
    throw Error("--ap \"" + text + "\": empty name in the comma-separated list");
  return names;
}

std::string state_list(const std::vector<std::uint8_t>& flags) {
  std::string s;
  for (std::size_t q = 0; q < flags.size(); ++q)
    if (flags[q]) s += (s.empty() ? "" : ", ") + std::to_string(q);
  return s.empty() ? "none" : s;
}

void print_table(const Dfa& dfa, std::ostream& out) {
  std::string ap;
  for (const auto& name : dfa.ap) ap += (ap.empty() ? "" : ", ") + name;
  out << "formula    " << dfa.formula << "\n"
      << "ap         " << (ap.empty() ? "(none)" : ap) << "   (letter bit k = ap[k])\n"
      << "states     " << dfa.num_states << " (initial " << dfa.initial << ", accepting "
      << state_list(dfa.accepting) << ", sinks " << state_list(dfa.sink) << ")\n"
      << "transitions\n";
  for (int q = 0; q < dfa.num_states; ++q) {
    out << "  state " << q;
    if (q == dfa.initial) out << " (initial)";
    if (dfa.accepting[q]) out << " (accepting)";
    if (dfa.sink[q]) out << " (sink)";
    out << "\n";
    for (const DfaEdge& e : dfa_edges(dfa, q)) out << "    -> " << e.to << "  on  " << e.guard << "\n";
  }
}

}  // namespace

void add_dfa_command(CLI::App& app, int& exit_code) {
  struct Options {
    std::string formula;
    std::string ap;
    bool dot = false;
    bool json = false;
  };
  auto options = std::make_shared<Options>();
  auto* sub = app.add_subcommand("dfa", "The minimised DFA of an scLTL formula");
  sub->add_option("FORMULA", options->formula, "scLTL formula, e.g. \"!p2 U p1\"")->required();
  auto* ap = sub->add_option("--ap", options->ap,
                             "atomic propositions, comma-separated, in letter-bit order "
                             "(default: the formula's atoms sorted by name)");
  auto* dot = sub->add_flag("--dot", options->dot, "print Graphviz DOT");
  auto* json = sub->add_flag("--json", options->json, "print one JSON object on stdout");
  dot->excludes(json);
  json->excludes(dot);
  sub->callback([options, ap, &exit_code] {
    std::vector<std::string> names;
    if (ap->count() > 0) {
      names = split_ap(options->ap);
    } else {
      names = formula_atoms(parse_formula(options->formula));
    }
    const Dfa dfa = build_dfa(options->formula, names);
    if (options->json) {
      std::cout << dfa_to_json(dfa).dump(2) << "\n";
    } else if (options->dot) {
      std::cout << dfa_to_dot(dfa);
    } else {
      print_table(dfa, std::cout);
    }
    exit_code = 0;
  });
}

}  // namespace mlsr::cli
