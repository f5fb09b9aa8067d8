// Tests of BoundedExp (core/bounded_exp.h): within 2 ulp of exp on its whole domain, in every lane
// position (the SIMD pairs and the scalar rest), the same bits in a pair as alone, exact at 0, and
// exp's own value outside the domain; and BoundedExpAbove, BoundedExp's values above a cutoff.
#include "core/bounded_exp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace fabloc {
namespace {

// |y - exp(x)| in units in the last place of exp(x), exp(x) taken in long double.
double UlpError(double x, double y) {
  const long double exact = std::exp(static_cast<long double>(x));
  const double rounded = static_cast<double>(exact);
  const double ulp = std::nextafter(rounded, std::numeric_limits<double>::infinity()) - rounded;
  return static_cast<double>(std::fabs(static_cast<long double>(y) - exact) / ulp);
}

TEST(BoundedExpTest, IsWithinTwoUlpOfExpOnItsDomain) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> domain(kBoundedExpLeast, 0.0);
  std::vector<double> x(100001), y(x.size());
  for (double& v : x) v = domain(rng);
  // The ends of the domain and the points where the table index and the exponent step change.
  x[0] = 0.0;
  x[1] = kBoundedExpLeast;
  x[2] = -std::log(2.0);
  x[3] = -std::log(2.0) / 64.0;
  x[4] = -std::log(2.0) / 32.0;
  x[5] = -1e-300;
  x[6] = -15.0;
  BoundedExp(x.data(), x.size(), y.data());  // odd count: the last value takes the scalar path
  double worst = 0.0;
  for (size_t i = 0; i < x.size(); ++i) worst = std::max(worst, UlpError(x[i], y[i]));
  EXPECT_LE(worst, 2.0);
  EXPECT_EQ(y[0], 1.0);
  EXPECT_EQ(y[5], 1.0);
}

TEST(BoundedExpTest, GivesExpOutsideItsDomain) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> x = {-inf, 0.5, -16.5, -700.0, std::nan(""), -1.0, 3.0, -800.0, -2.0};
  std::vector<double> y(x.size());
  BoundedExp(x.data(), x.size(), y.data());
  EXPECT_EQ(y[0], 0.0);
  EXPECT_EQ(y[1], std::exp(0.5));
  EXPECT_EQ(y[2], std::exp(-16.5));
  EXPECT_EQ(y[3], std::exp(-700.0));
  EXPECT_TRUE(std::isnan(y[4]));
  EXPECT_LE(UlpError(-1.0, y[5]), 2.0);  // in the domain, paired with NaN
  EXPECT_EQ(y[6], std::exp(3.0));
  EXPECT_EQ(y[7], 0.0);
  EXPECT_LE(UlpError(-2.0, y[8]), 2.0);
}

// The answer's floor masses take values in pairs in one engine and alone in another (how many come
// before them differs), so a value's bits must not depend on its lane.
TEST(BoundedExpTest, PairedValuesEqualValuesAlone) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> domain(kBoundedExpLeast, 0.0);
  std::vector<double> x(20001), y(x.size());
  for (double& v : x) v = domain(rng);
  BoundedExp(x.data(), x.size(), y.data());
  for (size_t i = 0; i < x.size(); ++i) {
    double alone = 0.0;
    BoundedExp(&x[i], 1, &alone);
    ASSERT_EQ(y[i], alone) << "x = " << x[i];
  }
}

TEST(BoundedExpTest, AboveACutoffGivesBoundedExpOfTheShiftedValuesAndZeroElsewhere) {
  const double inf = std::numeric_limits<double>::infinity();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> spread(-30.0, 2.0);
  const double shift = 2.0, cutoff = -13.0;  // kept values minus the shift lie in (-15, 0]
  std::vector<double> x(4001);
  for (double& v : x) v = spread(rng);
  x[0] = -inf;
  x[1] = std::nan("");
  x[2] = cutoff;  // not above it
  x[3] = std::nextafter(cutoff, 0.0);
  x[4] = 3.0;  // above the shift: exp's own value of 1.0
  std::vector<double> out(x.size());
  const size_t kept = BoundedExpAbove(x.data(), x.size(), shift, cutoff, out.data());
  size_t expected_kept = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > cutoff)) {
      EXPECT_EQ(out[i], 0.0) << "x = " << x[i];
      continue;
    }
    ++expected_kept;
    const double shifted = x[i] - shift;
    double alone = 0.0;
    BoundedExp(&shifted, 1, &alone);
    EXPECT_EQ(out[i], alone) << "x = " << x[i];
  }
  EXPECT_EQ(kept, expected_kept);
  EXPECT_EQ(out[4], std::exp(1.0));
}

}  // namespace
}  // namespace fabloc
