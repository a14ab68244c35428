// Errors thrown inside the verifier's OpenMP parallel region keep their kind and
// message (common/core/parallel_errors.hpp): a bad-input Error thrown in one iteration of
// a parallel loop on four threads comes out as that Error; the verifier passes on
// an error of its trajectory loop and of its per-thread set-up unchanged (no
// wrapping, no deadlock), with the message of the place that threw.
#include <gtest/gtest.h>

#include <omp.h>

#include <atomic>
#include <stdexcept>
#include <string>

#include "common/core/error.hpp"
#include "common/core/parallel_errors.hpp"
#include "common/files/policy_table.hpp"
#include "common/spec/problem.hpp"
#include "support/test_support.hpp"
#include "synth/pipeline/synthesis.hpp"
#include "verify/verifier.hpp"

namespace mlsr {
namespace {

TEST(ParallelErrors, TheFirstErrorLeavesTheRegionWithItsKindAndMessage) {
  for (const ErrorKind kind : {ErrorKind::bad_input, ErrorKind::internal}) {
    ParallelErrors errors;
    std::atomic<int> done{0};
#pragma omp parallel num_threads(4)
    {
#pragma omp for schedule(dynamic, 1)
      for (int k = 0; k < 1000; ++k) {
        if (errors.failed()) continue;
        errors.capture([&] {
          if (k == 37) throw Error("iteration 37 failed: key 'x' = 3, expected 1", kind);
          ++done;
        });
      }
    }
    try {
      errors.rethrow();
      FAIL() << "no error rethrown";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), kind);
      EXPECT_STREQ(e.what(), "iteration 37 failed: key 'x' = 3, expected 1");
    }
    EXPECT_LT(done.load(), 1000);
  }
  // Other exceptions keep their type.
  ParallelErrors errors;
#pragma omp parallel num_threads(2)
  errors.capture([] { throw std::out_of_range("index"); });
  EXPECT_THROW(errors.rethrow(), std::out_of_range);
  ParallelErrors none;
  EXPECT_NO_THROW(none.rethrow());
}

PolicyTable small_policy() {
  Problem p = load_problem(test::source_path("experiments/carpark1d.toml"));
  return make_policy_table(synthesize(p));
}

VerifyOptions quick(const PolicyTable& t) {
  VerifyOptions o = default_verify_options(t);
  o.samples = 50;
  o.horizon = 50;
  o.threads = 2;
  return o;
}

TEST(ParallelErrors, TheVerifierPassesOnErrorsFromItsParallelRegion) {
  const PolicyTable good = small_policy();
  // Set-up of each thread's simulator: a gain block of the wrong shape.
  {
    PolicyTable t = good;
    t.F[0] = Eigen::MatrixXd::Zero(2, 3);
    try {
      (void)verify_policy(t, quick(t));
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::internal);
      EXPECT_STREQ(e.what(), "internal error: RefinedController: F_ij has the wrong shape");
    }
  }
  // Inside the trajectory loop: a present state whose policy has no input.
  {
    PolicyTable t = good;
    for (auto& u : t.input) u = -1;
    try {
      (void)verify_policy(t, quick(t));
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::internal);
      EXPECT_EQ(std::string(e.what()).rfind("internal error: ", 0), 0u) << e.what();
      EXPECT_EQ(std::string(e.what()).find("verification failed"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace mlsr
