#include "common/abstraction/axis_masses.hpp"

#include <algorithm>
#include <cmath>

#include "common/model/gaussian.hpp"

namespace mlsr {

void axis_factors(double mean, double sigma, double lower, double width, int cells, double tolerance,
                  AxisFactors& out) {
  auto cell_mass = [&](int k) {
    const double a = (lower + width * k - mean) / sigma;
    const double b = (lower + width * (k + 1) - mean) / sigma;
    return normal_interval_mass(a, b);
  };
  int centre = static_cast<int>(std::floor((mean - lower) / width));
  centre = std::clamp(centre, 0, cells - 1);
  // The mode cell may be a neighbour of the cell holding the mean when the mean
  // is clamped; walk uphill first so the range is the one around the maximum.
  while (centre > 0 && cell_mass(centre - 1) > cell_mass(centre)) --centre;
  while (centre + 1 < cells && cell_mass(centre + 1) > cell_mass(centre)) ++centre;
  int lo = centre, hi = centre;
  const auto keep = [&](double m) { return m >= tolerance && m > 0.0; };
  while (lo > 0 && keep(cell_mass(lo - 1))) --lo;
  while (hi + 1 < cells && keep(cell_mass(hi + 1))) ++hi;
  out.first = lo;
  out.mass.clear();
  double kept = 0.0;
  for (int k = lo; k <= hi; ++k) {
    const double m = cell_mass(k);
    out.mass.push_back(keep(m) ? m : 0.0);
    kept += out.mass.back();
  }
  out.in_box = normal_interval_mass((lower - mean) / sigma, (lower + width * cells - mean) / sigma);
  out.dropped = std::max(0.0, out.in_box - kept);
}


}  // namespace mlsr
