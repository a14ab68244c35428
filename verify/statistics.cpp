#include "verify/statistics.hpp"

#include <algorithm>
#include <string>

#include <boost/math/distributions/beta.hpp>

#include "common/core/error.hpp"

namespace mlsr {

BinomialInterval clopper_pearson(std::int64_t k, std::int64_t n, double alpha) {
  if (k < 0 || n < 0 || k > n)
    throw Error("clopper_pearson: need 0 ≤ successes ≤ trials, got " + std::to_string(k) + " of " + std::to_string(n),
                ErrorKind::internal);
  if (!(alpha > 0.0 && alpha < 1.0))
    throw Error("clopper_pearson: α must lie in (0, 1), got " + std::to_string(alpha));
  BinomialInterval out;
  if (n == 0) return out;
  const auto kd = static_cast<double>(k), nd = static_cast<double>(n);
  if (k > 0) out.low = boost::math::quantile(boost::math::beta_distribution<double>(kd, nd - kd + 1.0), alpha / 2.0);
  if (k < n) out.high = boost::math::quantile(boost::math::beta_distribution<double>(kd + 1.0, nd - kd), 1.0 - alpha / 2.0);
  return out;
}

double bonferroni_alpha(double confidence, std::int64_t tests) {
  if (!(confidence > 0.0 && confidence < 1.0))
    throw Error("confidence must lie in (0, 1), got " + std::to_string(confidence));
  return (1.0 - confidence) / static_cast<double>(std::max<std::int64_t>(tests, 1));
}

}  // namespace mlsr
