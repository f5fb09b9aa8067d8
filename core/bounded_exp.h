// exp(x) for the arguments the posterior answer's floor masses take, x in [-16, 0] (a place's weight
// relative to the heaviest, which the answer cuts off at e^-15): two at a time and without a call per
// value, within 2 ulp of the exact value. The answer's floor masses are thousands of these a query,
// where libm's exp, one call per value, was the largest single cost. The reference and the fast
// engine share the answer tail that calls it, so they agree bit for bit whatever its rounding.
#pragma once

#include <cstddef>

namespace fabloc {

// The least argument BoundedExp computes itself; below it (and for NaN or x > 0) it falls back to
// std::exp, so any argument gets exp's value.
inline constexpr double kBoundedExpLeast = -16.0;

// out[i] = exp(x[i]) for i in [0, n).
void BoundedExp(const double* x, size_t n, double* out);

// out[i] = exp(x[i] - shift) where x[i] > cutoff, else 0, for i in [0, n); returns how many are
// above the cutoff. Each value is BoundedExp's of x[i] - shift, bit for bit: the posterior answer's
// weights relative to the heaviest, in one pass without gathering the kept ones first.
size_t BoundedExpAbove(const double* x, size_t n, double shift, double cutoff, double* out);

}  // namespace fabloc
