#include "plots/sweep_data.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/core/error.hpp"
#include "common/files/text_file.hpp"
#include "plots/figure.hpp"

namespace mlsr::plots {

namespace {

std::string read_all(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot read sweep file " + path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string trim(std::string s) {
  const auto a = s.find_first_not_of(" \t\r\n\"");
  const auto b = s.find_last_not_of(" \t\r\n\"");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

double number(const nlohmann::json& v, const std::string& path) {
  if (v.is_number()) return v.get<double>();
  if (v.is_null()) return std::numeric_limits<double>::infinity();
  if (v.is_boolean()) return v.get<bool>() ? 1 : 0;
  throw Error("sweep file " + path + ": expected a number, got " + v.dump());
}

SweepRow row_from_object(const nlohmann::json& o, const std::string& path) {
  if (!o.is_object() || !o.contains("epsilon") || !o.contains("delta"))
    throw Error("sweep file " + path + ": each entry needs \"epsilon\" and \"delta\", got " + o.dump());
  SweepRow r;
  r.epsilon = number(o["epsilon"], path);
  r.delta = number(o["delta"], path);
  if (o.contains("feasible")) r.feasible = number(o["feasible"], path) != 0;
  if (o.contains("r")) r.r = number(o["r"], path);
  return r;
}

std::vector<SweepRow> from_json(const nlohmann::json& j, const std::string& path) {
  std::vector<SweepRow> rows;
  const nlohmann::json* list = nullptr;
  if (j.is_array()) list = &j;
  else if (j.is_object() && j.contains("sweep") && j["sweep"].is_array()) list = &j["sweep"];
  if (list) {
    for (const auto& o : *list) rows.push_back(row_from_object(o, path));
    return rows;
  }
  if (j.is_object() && j.contains("epsilon") && j.contains("delta") && j["epsilon"].is_array() &&
      j["delta"].is_array()) {
    if (j["epsilon"].size() != j["delta"].size())
      throw Error("sweep file " + path + ": \"epsilon\" and \"delta\" have different lengths");
    for (size_t k = 0; k < j["epsilon"].size(); ++k) {
      SweepRow r;
      r.epsilon = number(j["epsilon"][k], path);
      r.delta = number(j["delta"][k], path);
      if (j.contains("feasible") && j["feasible"].is_array() && k < j["feasible"].size())
        r.feasible = number(j["feasible"][k], path) != 0;
      if (j.contains("r") && j["r"].is_array() && k < j["r"].size()) r.r = number(j["r"][k], path);
      rows.push_back(r);
    }
    return rows;
  }
  throw Error("sweep file " + path +
              ": expected {\"sweep\": [{\"epsilon\", \"delta\"}, …]}, an array of such objects, or parallel "
              "\"epsilon\"/\"delta\" arrays");
}

std::vector<SweepRow> from_csv(const std::string& text, const std::string& path) {
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  std::vector<SweepRow> rows;
  int e = -1, d = -1, f = -1, r = -1;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) cells.push_back(trim(cell));
    if (header.empty()) {
      header = cells;
      for (size_t k = 0; k < header.size(); ++k) {
        if (header[k] == "epsilon") e = static_cast<int>(k);
        if (header[k] == "delta") d = static_cast<int>(k);
        if (header[k] == "feasible") f = static_cast<int>(k);
        if (header[k] == "r") r = static_cast<int>(k);
      }
      if (e < 0 || d < 0)
        throw Error("sweep file " + path + " line " + std::to_string(line_no) +
                    ": the header must name columns `epsilon` and `delta`, got: " + line);
      continue;
    }
    auto value = [&](int k) {
      if (k >= static_cast<int>(cells.size()))
        throw Error("sweep file " + path + " line " + std::to_string(line_no) + ": too few columns: " + line);
      const std::string& v = cells[static_cast<size_t>(k)];
      if (v == "true") return 1.0;
      if (v == "false") return 0.0;
      try {
        return std::stod(v);
      } catch (...) {
        throw Error("sweep file " + path + " line " + std::to_string(line_no) + ": not a number: '" + v + "'");
      }
    };
    SweepRow row;
    row.epsilon = value(e);
    row.delta = value(d);
    if (f >= 0) row.feasible = value(f) != 0;
    if (r >= 0) row.r = value(r);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace

std::vector<SweepRow> sweep_rows(const std::vector<SweepPoint>& points) {
  std::vector<SweepRow> rows;
  for (const auto& p : points) rows.push_back({p.epsilon, p.feasible ? p.delta : 1.0, p.feasible, p.r});
  std::sort(rows.begin(), rows.end(), [](const SweepRow& a, const SweepRow& b) { return a.epsilon < b.epsilon; });
  return rows;
}

std::vector<SweepRow> read_sweep_file(const std::string& path) {
  const std::string text = read_all(path);
  const std::string t = trim(text);
  std::vector<SweepRow> rows;
  if (!t.empty() && (t[0] == '{' || t[0] == '[')) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const std::exception& ex) {
      throw Error("sweep file " + path + ": not valid JSON: " + ex.what());
    }
    rows = from_json(j, path);
  } else {
    rows = from_csv(text, path);
  }
  if (rows.empty()) throw Error("sweep file " + path + ": no rows");
  // NaN would also break the sort's ordering (a damaged file must be refused, not crash).
  for (size_t k = 0; k < rows.size(); ++k)
    if (!std::isfinite(rows[k].epsilon) || std::isnan(rows[k].delta) || std::isnan(rows[k].r))
      throw Error("sweep file " + path + ": row " + std::to_string(k + 1) + " has epsilon " +
                  std::to_string(rows[k].epsilon) + ", delta " + std::to_string(rows[k].delta) +
                  "; expected a finite epsilon and numbers (not NaN)");
  std::sort(rows.begin(), rows.end(), [](const SweepRow& a, const SweepRow& b) { return a.epsilon < b.epsilon; });
  return rows;
}

void write_sweep_csv(const std::string& path, const std::vector<SweepRow>& rows) {
  std::ostringstream f;
  f << "# single-layer trade-off: delta = delta_11 of one layer with precision epsilon (SPEC §5)\n";
  f << "epsilon,delta,feasible,r\n";
  for (const auto& r : rows)
    f << format_number(r.epsilon) << "," << format_number(r.delta) << "," << (r.feasible ? 1 : 0) << ","
      << format_number(r.r) << "\n";
  write_text_file(path, f.str());
}

}  // namespace mlsr::plots
