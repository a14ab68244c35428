#include "plots/figure.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "common/core/error.hpp"
#include "common/files/text_file.hpp"

namespace mlsr::plots {

std::string format_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.10g", value == 0.0 ? 0.0 : value);  // no "-0"
  return buffer;
}

std::string format_table(const DataTable& table, const std::string& figure_name) {
  std::ostringstream out;
  out << "# mlsr figure " << figure_name << ": " << table.file << "\n";
  for (const auto& note : table.notes) out << "# " << note << "\n";
  out << "#";
  for (const auto& c : table.columns) out << " " << c;
  out << "\n";
  for (const auto& row : table.rows) {
    ensure(row.empty() || row.size() == table.columns.size(),
           "plot data " + table.file + ": row of " + std::to_string(row.size()) + " values for " +
               std::to_string(table.columns.size()) + " columns");
    for (size_t k = 0; k < row.size(); ++k) out << (k ? " " : "") << format_number(row[k]);
    out << "\n";
  }
  return out.str();
}

void write_figure_data(const Figure& figure, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  for (const auto& table : figure.data) {
    const std::string path = (std::filesystem::path(dir) / table.file).string();
    write_text_file(path, format_table(table, figure.name));
  }
}

std::string gnuplot_quote(const std::string& text) {
  std::string q = "\"";
  for (char c : text) {
    if (c == '\n') {
      q += "\\n";
      continue;
    }
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

std::string series_colour(int index) {
  static const char* palette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                  "#9467bd", "#8c564b", "#e377c2", "#17becf"};
  const int n = static_cast<int>(sizeof palette / sizeof palette[0]);
  return palette[((index % n) + n) % n];
}

}  // namespace mlsr::plots
