// The kNN search's 16-bit accumulators for several shifts; see knn_narrow_lanes.h.
#include "core/knn_narrow_lanes.h"

#include <algorithm>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define FABLOC_KNN_NARROW_LANES_SSE41 1
#endif

namespace fabloc {
namespace {

// NarrowLaneValue, inlined into the loops. The float product rounds to nearest, and integers below
// 2^24 are floats, so its floor plus 1 is above the exact product.
inline uint16_t Quantized(float value, float scale) {
  const auto above = static_cast<int32_t>(value * scale) + 1;
  return static_cast<uint16_t>(std::min<int32_t>(above, kNarrowLaneFull));
}

size_t AddMinScalar(const uint32_t* scans, const float* values, size_t count, const uint16_t* query, float scale,
                    uint16_t* lanes, uint32_t* met) {
  size_t appended = 0;
  for (size_t i = 0; i < count; ++i) {
    uint16_t* m = lanes + static_cast<size_t>(scans[i]) * kKnnLanes;
    met[appended] = scans[i];  // kept only if the scan is met here first (no branch to mispredict)
    appended += m[0] == 0;
    const uint16_t b = Quantized(values[i], scale);
    for (size_t j = 0; j < kKnnLanes; ++j) {
      const uint32_t sum = static_cast<uint32_t>(m[j]) + std::min(query[j], b);
      m[j] = static_cast<uint16_t>(std::min<uint32_t>(sum, kNarrowLaneFull));
    }
  }
  return appended;
}

size_t TakeReachingScalar(const uint32_t* met, size_t count, uint16_t* lanes, const float* scan_sums,
                          const float* query_sums, const float* reach, ReachingScan* out) {
  size_t written = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t s = met[i];
    uint16_t* m = lanes + static_cast<size_t>(s) * kKnnLanes;
    uint32_t shifts = 0;
    for (size_t j = 0; j < kKnnLanes; ++j) {
      const auto sum = static_cast<float>(m[j]);
      const float need = reach[j] * (query_sums[j] + scan_sums[s]);
      const bool reaches = m[j] == kNarrowLaneFull || (sum + sum) * kKnnReachAllowance >= need;
      shifts |= static_cast<uint32_t>(reaches) << j;
    }
    if (shifts != 0) {
      out[written].scan = s;
      out[written].shifts = shifts;
      for (size_t j = 0; j < kKnnLanes; ++j) out[written].lanes[j] = static_cast<float>(m[j]);
      ++written;
    }
    std::fill_n(m, kKnnLanes, uint16_t{0});
  }
  return written;
}

#if defined(FABLOC_KNN_NARROW_LANES_SSE41)
bool HasSse41() {
  static const bool has = __builtin_cpu_supports("sse4.1");
  return has;
}

// AddMinScalar's loop, the eight lanes in one register; the values quantized first, eight at a
// time, a chunk of postings at once.
[[gnu::target("sse4.1")]] size_t AddMinSse41(const uint32_t* scans, const float* values, size_t count,
                                             const uint16_t* query, float scale, uint16_t* lanes, uint32_t* met) {
  constexpr size_t kChunk = 256;
  alignas(16) uint16_t quantized[kChunk];
  const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(query));
  const __m128 s = _mm_set1_ps(scale);
  const __m128i one = _mm_set1_epi32(1);
  size_t appended = 0;
  for (size_t from = 0; from < count; from += kChunk) {
    const size_t chunk = std::min(kChunk, count - from);
    size_t t = 0;
    for (; t + 8 <= chunk; t += 8) {
      // Quantized's steps, eight values at once (the pack saturates where its min does).
      const __m128i low = _mm_add_epi32(_mm_cvttps_epi32(_mm_mul_ps(_mm_loadu_ps(values + from + t), s)), one);
      const __m128i high = _mm_add_epi32(_mm_cvttps_epi32(_mm_mul_ps(_mm_loadu_ps(values + from + t + 4), s)), one);
      _mm_store_si128(reinterpret_cast<__m128i*>(quantized + t), _mm_packus_epi32(low, high));
    }
    for (; t < chunk; ++t) quantized[t] = Quantized(values[from + t], scale);
    for (t = 0; t < chunk; ++t) {
      const uint32_t scan = scans[from + t];
      auto* m = reinterpret_cast<__m128i*>(lanes + static_cast<size_t>(scan) * kKnnLanes);
      const __m128i before = _mm_load_si128(m);
      met[appended] = scan;
      appended += (_mm_cvtsi128_si32(before) & 0xffff) == 0;
      const __m128i b = _mm_set1_epi16(static_cast<short>(quantized[t]));
      _mm_store_si128(m, _mm_adds_epu16(before, _mm_min_epu16(q, b)));
    }
  }
  return appended;
}

// TakeReachingScalar's loop, the eight lanes in two registers of four floats.
[[gnu::target("sse4.1")]] size_t TakeReachingSse41(const uint32_t* met, size_t count, uint16_t* lanes,
                                                   const float* scan_sums, const float* query_sums,
                                                   const float* reach, ReachingScan* out) {
  const __m128 q_low = _mm_loadu_ps(query_sums), q_high = _mm_loadu_ps(query_sums + 4);
  const __m128 r_low = _mm_loadu_ps(reach), r_high = _mm_loadu_ps(reach + 4);
  const __m128 allowance = _mm_set1_ps(kKnnReachAllowance);
  const __m128i full = _mm_set1_epi16(static_cast<short>(kNarrowLaneFull)), zero = _mm_setzero_si128();
  size_t written = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t s = met[i];
    auto* m = reinterpret_cast<__m128i*>(lanes + static_cast<size_t>(s) * kKnnLanes);
    const __m128i sums = _mm_load_si128(m);
    const __m128 low = _mm_cvtepi32_ps(_mm_cvtepu16_epi32(sums));
    const __m128 high = _mm_cvtepi32_ps(_mm_cvtepu16_epi32(_mm_srli_si128(sums, 8)));
    const __m128 scan_sum = _mm_set1_ps(scan_sums[s]);
    const __m128 need_low = _mm_mul_ps(r_low, _mm_add_ps(q_low, scan_sum));
    const __m128 need_high = _mm_mul_ps(r_high, _mm_add_ps(q_high, scan_sum));
    const __m128 have_low = _mm_mul_ps(_mm_add_ps(low, low), allowance);
    const __m128 have_high = _mm_mul_ps(_mm_add_ps(high, high), allowance);
    const auto saturated = static_cast<uint32_t>(_mm_movemask_epi8(_mm_packs_epi16(_mm_cmpeq_epi16(sums, full), zero)));
    const auto shifts = saturated | static_cast<uint32_t>(_mm_movemask_ps(_mm_cmpge_ps(have_low, need_low))) |
                        static_cast<uint32_t>(_mm_movemask_ps(_mm_cmpge_ps(have_high, need_high))) << 4;
    _mm_store_si128(m, zero);
    if (shifts != 0) {
      out[written].scan = s;
      out[written].shifts = shifts;
      _mm_storeu_ps(out[written].lanes, low);
      _mm_storeu_ps(out[written].lanes + 4, high);
      ++written;
    }
  }
  return written;
}
#endif

bool UseSse41() {
#if defined(FABLOC_KNN_NARROW_LANES_SSE41)
  return ChosenKnnLaneKernel() == KnnLaneKernel::kBest && HasSse41();
#else
  return false;
#endif
}

}  // namespace

uint16_t NarrowLaneValue(float value, float scale) { return Quantized(value, scale); }

size_t AddMinToNarrowLanes(const uint32_t* scans, const float* values, size_t count, const uint16_t* query,
                           float scale, uint16_t* lanes, uint32_t* met) {
#if defined(FABLOC_KNN_NARROW_LANES_SSE41)
  if (UseSse41()) return AddMinSse41(scans, values, count, query, scale, lanes, met);
#endif
  return AddMinScalar(scans, values, count, query, scale, lanes, met);
}

size_t TakeReachingNarrowScans(const uint32_t* met, size_t count, uint16_t* lanes, const float* scan_sums,
                               const float* query_sums, const float* reach, ReachingScan* out) {
#if defined(FABLOC_KNN_NARROW_LANES_SSE41)
  if (UseSse41()) return TakeReachingSse41(met, count, lanes, scan_sums, query_sums, reach, out);
#endif
  return TakeReachingScalar(met, count, lanes, scan_sums, query_sums, reach, out);
}

}  // namespace fabloc
