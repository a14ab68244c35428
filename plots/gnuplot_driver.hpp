// Runs gnuplot (through gnuplot-iostream) on a Figure: the common terminal setup.
//
// render_figure writes the figure's .dat files and its script DIR/name.gp (which
// re-draws the figure with `gnuplot name.gp` from DIR, PNG by default), then
// draws DIR/name.png (pngcairo) and DIR/name.svg (svg), each in its own gnuplot
// process started in DIR. gnuplot's messages go to DIR/name.log, which is
// removed when the drawing succeeded. Throws Error (internal: an environment
// failure) when gnuplot is missing — naming how to install it — or when an
// image was not produced (quoting gnuplot's messages).
//
// The gnuplot executable is $MLSR_GNUPLOT if set, else `gnuplot` on PATH.
#pragma once

#include <string>
#include <vector>

#include "plots/figure.hpp"

namespace mlsr::plots {

// The gnuplot command found, or "" when none.
std::string find_gnuplot();
bool gnuplot_available();

struct RenderedFigure {
  std::string name, title;
  std::string png, svg, script;      // file names relative to the directory
  std::vector<std::string> data;     // .dat file names
};

struct RenderOptions {
  bool png = true, svg = true;
};

RenderedFigure render_figure(const Figure& figure, const std::string& dir, const RenderOptions& options = {});

}  // namespace mlsr::plots
