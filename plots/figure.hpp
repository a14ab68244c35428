// A figure as data plus a drawing script, independent of gnuplot itself.
//
// A Figure holds the numbers that are plotted (DataTables, written as plain
// whitespace-separated .dat files next to the image, readable by any tool)
// and the gnuplot commands that draw them (reading the .dat files by name,
// relative to the output directory; no terminal or output settings: those come
// from gnuplot_driver.hpp). Chart files compute Figures from PolicyTables etc.;
// only gnuplot_driver runs gnuplot, so every number can be tested without it.
//
// .dat format: comment lines start with '#': the first names the figure, the
// following ones are free-form notes, the last one lists the columns. Then one
// row per line, numbers printed with format_number (%.10g; NaN as "nan"); an
// empty row is written as an empty line (a block separator for gnuplot).
#pragma once

#include <string>
#include <vector>

namespace mlsr::plots {

struct DataTable {
  std::string file;                       // e.g. "bounds_1.dat" (no directory)
  std::vector<std::string> notes;         // comment lines (without '#')
  std::vector<std::string> columns;       // column names
  std::vector<std::vector<double>> rows;  // each columns.size() values, or empty (block break)
};

struct Figure {
  std::string name;     // file stem: DIR/name.png, DIR/name.svg, DIR/name.gp
  std::string title;    // one line, for reports
  std::vector<DataTable> data;
  std::string script;   // gnuplot commands
  int width = 960, height = 600;  // pixels (PNG) / points (SVG)
};

// %.10g, "nan" for NaN, "inf"/"-inf".
std::string format_number(double value);
// The text of the .dat file.
std::string format_table(const DataTable& table, const std::string& figure_name);
// Writes every data table of the figure into dir. Throws Error naming the file.
void write_figure_data(const Figure& figure, const std::string& dir);

// Quotes a string for a gnuplot script ("..." with \" and \\ escaped).
std::string gnuplot_quote(const std::string& text);
// A colour per index (layer, policy): a fixed palette of distinguishable colours, "#rrggbb".
std::string series_colour(int index);

}  // namespace mlsr::plots
