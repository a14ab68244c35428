#include "plots/gnuplot_driver.hpp"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gnuplot-iostream.h>

#include "common/core/error.hpp"
#include "common/files/text_file.hpp"

namespace mlsr::plots {

namespace fs = std::filesystem;

namespace {

bool executable(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec) && ::access(p.c_str(), X_OK) == 0;
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Terminal setup shared by every figure.
std::string terminal(const std::string& kind, const Figure& f) {
  std::ostringstream s;
  if (kind == "png")
    s << "set terminal pngcairo size " << f.width << "," << f.height
      << " enhanced font 'DejaVu Sans,11' linewidth 1.3 background rgb 'white'\n";
  else
    s << "set terminal svg size " << f.width << "," << f.height
      << " dynamic enhanced font 'DejaVu Sans,11' linewidth 1.3 background rgb 'white'\n";
  return s.str();
}

const char* common_style =
    "set encoding utf8\n"
    "set termoption noenhanced\n"
    "set border lc rgb '#404040'\n"
    "set grid lc rgb '#d8d8d8' lw 0.6\n"
    "set key opaque box lc rgb '#c0c0c0'\n";

void draw(const Figure& figure, const fs::path& dir, const std::string& kind, const std::string& output) {
  const std::string command = find_gnuplot();
  const fs::path log = dir / (figure.name + ".log");
  const fs::path status = dir / (figure.name + ".status");
  std::error_code ec;
  fs::remove(dir / output, ec);
  fs::remove(status, ec);
  // gnuplot stops at the first error; writing the rest of the script must not kill us.
  struct sigaction ignore {}, previous {};
  ignore.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &ignore, &previous);
  {
    // gnuplot's exit status is written to `status` (gnuplot-iostream's pclose discards it).
    Gnuplot gp("{ " + shell_quote(command) + "; echo $? >" + shell_quote(status.string()) + "; } >" +
               shell_quote(log.string()) + " 2>&1");
    gp << "cd " << gnuplot_quote(dir.string()) << "\n"
       << terminal(kind, figure) << "set output " << gnuplot_quote(output) << "\n"
       << common_style << figure.script << "\nunset output\nexit\n";
  }  // the destructor waits for gnuplot to finish
  sigaction(SIGPIPE, &previous, nullptr);
  const std::string code = read_text(status);
  const std::string messages = read_text(log);
  fs::remove(status, ec);
  if (code.empty() || std::stoi(code) != 0)
    throw Error("gnuplot failed (exit status " + (code.empty() ? std::string("unknown") : code.substr(0, code.find('\n'))) +
                    ") drawing " + (dir / output).string() + ": " + messages,
                ErrorKind::internal);
  if (!fs::is_regular_file(dir / output, ec) || fs::file_size(dir / output, ec) == 0)
    throw Error("gnuplot did not draw " + (dir / output).string() + ": " + messages, ErrorKind::internal);
  fs::remove(log, ec);
}

}  // namespace

std::string find_gnuplot() {
  if (const char* env = std::getenv("MLSR_GNUPLOT"); env && *env) return executable(env) ? env : "";
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::stringstream dirs(path);
  std::string d;
  while (std::getline(dirs, d, ':')) {
    if (d.empty()) continue;
    const fs::path p = fs::path(d) / "gnuplot";
    if (executable(p)) return p.string();
  }
  return "";
}

bool gnuplot_available() { return !find_gnuplot().empty(); }

RenderedFigure render_figure(const Figure& figure, const std::string& dir, const RenderOptions& options) {
  if (!gnuplot_available())
    throw Error("cannot draw figure '" + figure.name +
                    "': gnuplot not found (not on PATH, and MLSR_GNUPLOT is not set to an executable); "
                    "install it with `apt-get install gnuplot-nox`; nothing was written to " + dir,
                ErrorKind::internal);
  std::error_code ec;
  fs::create_directories(dir, ec);
  write_figure_data(figure, dir);
  RenderedFigure r;
  r.name = figure.name;
  r.title = figure.title;
  for (const auto& t : figure.data) r.data.push_back(t.file);
  r.script = figure.name + ".gp";
  {
    std::ostringstream f;
    f << "# mlsr figure " << figure.name << ": " << figure.title << "\n"
      << "# Re-draw from this directory with: gnuplot " << r.script << "\n"
      << terminal("png", figure) << "set output " << gnuplot_quote(figure.name + ".png") << "\n"
      << common_style << figure.script << "\nunset output\n";
    write_text_file((fs::path(dir) / r.script).string(), f.str());
  }
  if (options.png) {
    r.png = figure.name + ".png";
    draw(figure, dir, "png", r.png);
  }
  if (options.svg) {
    r.svg = figure.name + ".svg";
    draw(figure, dir, "svg", r.svg);
  }
  return r;
}

}  // namespace mlsr::plots
