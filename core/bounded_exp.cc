// exp on [-16, 0] in SIMD lanes; see bounded_exp.h.
//
// x = (32 m + j) ln2 / 32 + r with |r| <= ln2 / 64, so exp(x) = 2^m * 2^(j/32) * exp(r): a table of
// the 32 values 2^(j/32), a degree-6 polynomial for exp(r) - 1 (its truncation error r^7/7! is below
// 1.2e-17), and 2^m added to the exponent bits (the result is normal on the whole domain).
#include "core/bounded_exp.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define FABLOC_BOUNDED_EXP_AVX2 1
#endif

namespace fabloc {
namespace {

constexpr double kThirtyTwoOverLn2 = 46.166241308446828;  // 32 / ln 2

constexpr double kMagic = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer in the low bits

struct Constants {
  double ln2_hi;
  double ln2_lo;
  std::array<double, 32> table;  // 2^(j/32), rounded from long double
};

const Constants& Get() {
  static const Constants constants = [] {
    Constants c;
    const long double ln2_32 = 0.693147180559945309417232121458176568L / 32.0L;
    // The high part keeps 42 significant bits (its low 11 mantissa bits zero).
    double hi = static_cast<double>(ln2_32);
    uint64_t bits;
    std::memcpy(&bits, &hi, sizeof(bits));
    bits &= ~uint64_t{0x7FF};
    std::memcpy(&hi, &bits, sizeof(bits));
    c.ln2_hi = hi;
    c.ln2_lo = static_cast<double>(ln2_32 - static_cast<long double>(hi));
    for (int j = 0; j < 32; ++j) c.table[j] = static_cast<double>(std::exp2l(static_cast<long double>(j) / 32.0L));
    return c;
  }();
  return constants;
}

// exp(r) - 1 for |r| <= ln2 / 64.
inline double Polynomial(double r) {
  return r + r * r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120 + r * (1.0 / 720)))));
}

// 2^(k div 32) as an addend to a double's bits (k div 32 rounds down: k = 32 m + (k & 31)).
inline uint64_t ExponentStep(int32_t k) { return static_cast<uint64_t>(static_cast<int64_t>(k >> 5)) << 52; }

bool InDomain(double x) { return x >= kBoundedExpLeast && x <= 0.0; }

double One(double x, const Constants& c) {
  if (!InDomain(x)) return std::exp(x);
  const double shifted = x * kThirtyTwoOverLn2 + kMagic;
  const double k = shifted - kMagic;
  int64_t shifted_bits;
  std::memcpy(&shifted_bits, &shifted, sizeof(shifted_bits));
  const int32_t ki = static_cast<int32_t>(static_cast<uint32_t>(shifted_bits));
  const double r = (x - k * c.ln2_hi) - k * c.ln2_lo;
  const double t = c.table[ki & 31];
  double y = t + t * Polynomial(r);
  uint64_t bits;
  std::memcpy(&bits, &y, sizeof(bits));
  bits += ExponentStep(ki);
  std::memcpy(&y, &bits, sizeof(bits));
  return y;
}

#if defined(__SSE2__)
// Whether both lanes of v are in [kBoundedExpLeast, 0] (false for NaN).
inline bool PairInDomain(__m128d v) {
  return _mm_movemask_pd(_mm_and_pd(_mm_cmpge_pd(v, _mm_set1_pd(kBoundedExpLeast)), _mm_cmple_pd(v, _mm_setzero_pd()))) == 3;
}

// exp of both lanes of v, each in the domain: One's operations, lane by lane, so the same bits.
inline __m128d Pair(__m128d v, const Constants& c) {
  const __m128d scale = _mm_set1_pd(kThirtyTwoOverLn2), magic = _mm_set1_pd(kMagic);
  const __m128d shifted = _mm_add_pd(_mm_mul_pd(v, scale), magic);
  const __m128d k = _mm_sub_pd(shifted, magic);
  const __m128d r = _mm_sub_pd(_mm_sub_pd(v, _mm_mul_pd(k, _mm_set1_pd(c.ln2_hi))), _mm_mul_pd(k, _mm_set1_pd(c.ln2_lo)));
  __m128d p = _mm_add_pd(_mm_set1_pd(1.0 / 120), _mm_mul_pd(r, _mm_set1_pd(1.0 / 720)));
  p = _mm_add_pd(_mm_set1_pd(1.0 / 24), _mm_mul_pd(r, p));
  p = _mm_add_pd(_mm_set1_pd(1.0 / 6), _mm_mul_pd(r, p));
  p = _mm_add_pd(_mm_set1_pd(1.0 / 2), _mm_mul_pd(r, p));
  p = _mm_add_pd(r, _mm_mul_pd(_mm_mul_pd(r, r), p));
  const __m128i ki = _mm_castpd_si128(shifted);  // k in the low 32 bits of each lane
  const int32_t k0 = _mm_cvtsi128_si32(ki);
  const int32_t k1 = _mm_cvtsi128_si32(_mm_srli_si128(ki, 8));
  const __m128d t = _mm_set_pd(c.table[k1 & 31], c.table[k0 & 31]);
  const __m128d y = _mm_add_pd(t, _mm_mul_pd(t, p));
  // ExponentStep of both lanes without leaving the register: shifted's bits are kMagic's plus k
  // (its unit in the last place is 1 over the whole domain), and k * 2^47 with its low 52 bits
  // cleared is (k div 32) * 2^52, modulo 2^64 as ExponentStep's.
  const __m128i k64 = _mm_sub_epi64(ki, _mm_castpd_si128(magic));
  const __m128i m = _mm_andnot_si128(_mm_set1_epi64x((int64_t{1} << 52) - 1), _mm_slli_epi64(k64, 47));
  return _mm_castsi128_pd(_mm_add_epi64(_mm_castpd_si128(y), m));
}
#endif

#if defined(FABLOC_BOUNDED_EXP_AVX2)
// BoundedExpAbove's loop four lanes at a time, for processors with AVX2 (chosen at run time: the
// build targets the baseline x86-64). Each lane takes Pair's operations in the same order, and AVX2
// has no fused multiply-add (FMA is a separate feature, not enabled here), so every value has the
// same bits as the two-lane loop's. Returns the first index it did not do; `*kept` counts the
// values above the cutoff.
[[gnu::target("avx2")]] size_t AboveInFours(const double* x, size_t n, double shift, double cutoff, double* out,
                                            size_t* kept, const Constants& c) {
  const __m256d s = _mm256_set1_pd(shift), least = _mm256_set1_pd(cutoff);
  const __m256d scale = _mm256_set1_pd(kThirtyTwoOverLn2), magic = _mm256_set1_pd(kMagic);
  const __m256d ln2_hi = _mm256_set1_pd(c.ln2_hi), ln2_lo = _mm256_set1_pd(c.ln2_lo);
  const __m256d lowest = _mm256_set1_pd(kBoundedExpLeast), zero = _mm256_setzero_pd();
  const __m256i mantissa = _mm256_set1_epi64x((int64_t{1} << 52) - 1);
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256d v = _mm256_loadu_pd(x + i);
    const __m256d keep = _mm256_cmp_pd(v, least, _CMP_GT_OS);
    const int mask = _mm256_movemask_pd(keep);
    *kept += static_cast<size_t>(__builtin_popcount(static_cast<unsigned>(mask)));
    const __m256d arg = _mm256_and_pd(_mm256_sub_pd(v, s), keep);
    const __m256d in = _mm256_and_pd(_mm256_cmp_pd(arg, lowest, _CMP_GE_OS), _mm256_cmp_pd(arg, zero, _CMP_LE_OS));
    if (_mm256_movemask_pd(in) != 0xF) {
      for (size_t j = 0; j < 4; ++j) out[i + j] = (mask >> j & 1) ? One(x[i + j] - shift, c) : 0.0;
      continue;
    }
    const __m256d shifted = _mm256_add_pd(_mm256_mul_pd(arg, scale), magic);
    const __m256d k = _mm256_sub_pd(shifted, magic);
    const __m256d r = _mm256_sub_pd(_mm256_sub_pd(arg, _mm256_mul_pd(k, ln2_hi)), _mm256_mul_pd(k, ln2_lo));
    __m256d p = _mm256_add_pd(_mm256_set1_pd(1.0 / 120), _mm256_mul_pd(r, _mm256_set1_pd(1.0 / 720)));
    p = _mm256_add_pd(_mm256_set1_pd(1.0 / 24), _mm256_mul_pd(r, p));
    p = _mm256_add_pd(_mm256_set1_pd(1.0 / 6), _mm256_mul_pd(r, p));
    p = _mm256_add_pd(_mm256_set1_pd(1.0 / 2), _mm256_mul_pd(r, p));
    p = _mm256_add_pd(r, _mm256_mul_pd(_mm256_mul_pd(r, r), p));
    const __m256i ki = _mm256_castpd_si256(shifted);  // k in the low 32 bits of each lane
    alignas(32) int64_t lanes[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), ki);
    const __m256d t = _mm256_set_pd(c.table[lanes[3] & 31], c.table[lanes[2] & 31], c.table[lanes[1] & 31],
                                    c.table[lanes[0] & 31]);
    const __m256d y = _mm256_add_pd(t, _mm256_mul_pd(t, p));
    // Pair's exponent step, four lanes.
    const __m256i k64 = _mm256_sub_epi64(ki, _mm256_castpd_si256(magic));
    const __m256i m = _mm256_andnot_si256(mantissa, _mm256_slli_epi64(k64, 47));
    _mm256_storeu_pd(out + i, _mm256_and_pd(_mm256_castsi256_pd(_mm256_add_epi64(_mm256_castpd_si256(y), m)), keep));
  }
  return i;
}

bool HasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
#endif

}  // namespace

void BoundedExp(const double* x, size_t n, double* out) {
  const Constants& c = Get();
  size_t i = 0;
#if defined(__SSE2__)
  for (; i + 2 <= n; i += 2) {
    const __m128d v = _mm_loadu_pd(x + i);
    if (!PairInDomain(v)) {
      out[i] = One(x[i], c);
      out[i + 1] = One(x[i + 1], c);
      continue;
    }
    _mm_storeu_pd(out + i, Pair(v, c));
  }
#endif
  for (; i < n; ++i) out[i] = One(x[i], c);
}

size_t BoundedExpAbove(const double* x, size_t n, double shift, double cutoff, double* out) {
  const Constants& c = Get();
  size_t kept = 0, i = 0;
#if defined(FABLOC_BOUNDED_EXP_AVX2)
  if (HasAvx2()) i = AboveInFours(x, n, shift, cutoff, out, &kept, c);
#endif
#if defined(__SSE2__)
  const __m128d s = _mm_set1_pd(shift), least = _mm_set1_pd(cutoff);
  for (; i + 2 <= n; i += 2) {
    const __m128d v = _mm_loadu_pd(x + i);
    const __m128d keep = _mm_cmpgt_pd(v, least);
    const int mask = _mm_movemask_pd(keep);
    kept += static_cast<size_t>(__builtin_popcount(static_cast<unsigned>(mask)));
    // A lane not kept takes exp(0), then 0.
    const __m128d arg = _mm_and_pd(_mm_sub_pd(v, s), keep);
    if (!PairInDomain(arg)) {
      out[i] = (mask & 1) ? One(x[i] - shift, c) : 0.0;
      out[i + 1] = (mask & 2) ? One(x[i + 1] - shift, c) : 0.0;
      continue;
    }
    _mm_storeu_pd(out + i, _mm_and_pd(Pair(arg, c), keep));
  }
#endif
  for (; i < n; ++i) {
    const bool keep = x[i] > cutoff;
    out[i] = keep ? One(x[i] - shift, c) : 0.0;
    kept += keep ? 1 : 0;
  }
  return kept;
}

}  // namespace fabloc
