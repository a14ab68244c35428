// 1-D Gaussian cell masses along one grid axis (SPEC §3), shared by the exact
// and separable abstractions.
//
// axis_factors(mean, σ, lower, width, cells, tolerance, out): the masses of
// N(mean, σ²) over the cells [lower + width·k, lower + width·(k+1)), k = 0..cells−1,
// kept on the contiguous range around the mode where they are ≥ tolerance (the
// masses are unimodal in k; entries inside the range below tolerance are 0).
// out.in_box is the mass of the whole axis interval and out.dropped = in_box − Σ kept ≥ 0:
// the truncated mass of this axis. Each mass is within a few ulps of 1 of the exact value.
// Reuses out's storage (no allocation once its capacity suffices).
#pragma once

#include <vector>

namespace mlsr {

struct AxisFactors {
  int first = 0;  // first kept cell index
  std::vector<double> mass;
  double in_box = 0.0;   // mass of the whole grid interval
  double dropped = 0.0;  // in_box − Σ kept
};

void axis_factors(double mean, double sigma, double lower, double width, int cells, double tolerance,
                  AxisFactors& out);

}  // namespace mlsr
