// The kNN search's eight-lane accumulators; see knn_lanes.h.
#include "core/knn_lanes.h"

#include <algorithm>
#include <atomic>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define FABLOC_KNN_LANES_AVX2 1
#endif

namespace fabloc {
namespace {

// 1 + 2^-18: the float test's allowance for its rounding (knn_lanes.h).
constexpr float kRoundingAllowance = 1.0f + 0x1p-18f;

std::atomic<KnnLaneKernel> chosen_kernel{KnnLaneKernel::kBest};

// The lanes' test at one lane (knn_lanes.h).
inline bool Reaches(float sum, float query_sum, float scan_sum, float reach) {
  const float total = query_sum + scan_sum;
  const float need = reach * total;
  const float have = (sum + sum) * kRoundingAllowance;
  return have >= need;
}

size_t AddMinScalar(const uint32_t* scans, const float* values, size_t count, const float* query, float* lanes,
                    uint32_t* met) {
  size_t appended = 0;
  for (size_t i = 0; i < count; ++i) {
    float* m = lanes + static_cast<size_t>(scans[i]) * kKnnLanes;
    met[appended] = scans[i];  // kept only if the scan is met here first (no branch to mispredict)
    appended += m[0] == 0.0f;
    const float b = values[i];
    for (size_t j = 0; j < kKnnLanes; ++j) m[j] += std::min(query[j], b);
  }
  return appended;
}

size_t TakeReachingScalar(const uint32_t* met, size_t count, float* lanes, const float* scan_sums,
                          const float* query_sums, const float* reach, ReachingScan* out) {
  size_t written = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t s = met[i];
    float* m = lanes + static_cast<size_t>(s) * kKnnLanes;
    uint32_t shifts = 0;
    for (size_t j = 0; j < kKnnLanes; ++j) {
      shifts |= static_cast<uint32_t>(Reaches(m[j], query_sums[j], scan_sums[s], reach[j])) << j;
    }
    if (shifts != 0) {
      out[written].scan = s;
      out[written].shifts = shifts;
      std::copy_n(m, kKnnLanes, out[written].lanes);
      ++written;
    }
    std::fill_n(m, kKnnLanes, 0.0f);
  }
  return written;
}

#if defined(FABLOC_KNN_LANES_AVX2)
bool HasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}

// AddMinScalar's loop, the eight lanes in one register.
[[gnu::target("avx2")]] size_t AddMinAvx2(const uint32_t* scans, const float* values, size_t count,
                                          const float* query, float* lanes, uint32_t* met) {
  const __m256 q = _mm256_loadu_ps(query);
  size_t appended = 0;
  for (size_t i = 0; i < count; ++i) {
    float* m = lanes + static_cast<size_t>(scans[i]) * kKnnLanes;
    const __m256 before = _mm256_load_ps(m);
    met[appended] = scans[i];
    appended += _mm256_cvtss_f32(before) == 0.0f;
    // min(query, b) lane by lane: minps gives its second operand on ties, as std::min(query, b)
    // gives its first; the two are equal then.
    _mm256_store_ps(m, _mm256_add_ps(before, _mm256_min_ps(q, _mm256_broadcast_ss(values + i))));
  }
  return appended;
}

// TakeReachingScalar's loop, the eight lanes in one register.
[[gnu::target("avx2")]] size_t TakeReachingAvx2(const uint32_t* met, size_t count, float* lanes,
                                                const float* scan_sums, const float* query_sums, const float* reach,
                                                ReachingScan* out) {
  const __m256 q = _mm256_loadu_ps(query_sums), r = _mm256_loadu_ps(reach);
  const __m256 allowance = _mm256_set1_ps(kRoundingAllowance), zero = _mm256_setzero_ps();
  size_t written = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t s = met[i];
    float* m = lanes + static_cast<size_t>(s) * kKnnLanes;
    const __m256 sums = _mm256_load_ps(m);
    const __m256 need = _mm256_mul_ps(r, _mm256_add_ps(q, _mm256_broadcast_ss(scan_sums + s)));
    const __m256 have = _mm256_mul_ps(_mm256_add_ps(sums, sums), allowance);
    const auto shifts = static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(have, need, _CMP_GE_OQ)));
    _mm256_store_ps(m, zero);
    if (shifts != 0) {
      out[written].scan = s;
      out[written].shifts = shifts;
      _mm256_storeu_ps(out[written].lanes, sums);
      ++written;
    }
  }
  return written;
}
#endif

bool UseAvx2() {
#if defined(FABLOC_KNN_LANES_AVX2)
  return chosen_kernel.load(std::memory_order_relaxed) == KnnLaneKernel::kBest && HasAvx2();
#else
  return false;
#endif
}

}  // namespace

void UseKnnLaneKernel(KnnLaneKernel kernel) { chosen_kernel.store(kernel, std::memory_order_relaxed); }

size_t AddMinToLanes(const uint32_t* scans, const float* values, size_t count, const float* query, float* lanes,
                     uint32_t* met) {
#if defined(FABLOC_KNN_LANES_AVX2)
  if (UseAvx2()) return AddMinAvx2(scans, values, count, query, lanes, met);
#endif
  return AddMinScalar(scans, values, count, query, lanes, met);
}

size_t AddMinToLane(const uint32_t* scans, const float* values, size_t count, float query, float* lane,
                    uint32_t* met) {
  size_t appended = 0;
  for (size_t i = 0; i < count; ++i) {
    float& m = lane[scans[i]];
    met[appended] = scans[i];  // kept only if the scan is met here first (no branch to mispredict)
    appended += m == 0.0f;
    m += std::min(query, values[i]);
  }
  return appended;
}

size_t TakeReachingScansAtOneShift(const uint32_t* met, size_t count, float* lane, const float* scan_sums,
                                   float query_sum, float reach, ReachingScan* out) {
  size_t written = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t s = met[i];
    if (Reaches(lane[s], query_sum, scan_sums[s], reach)) {
      out[written].scan = s;
      out[written].shifts = 1;
      out[written].lanes[0] = lane[s];
      ++written;
    }
    lane[s] = 0.0f;
  }
  return written;
}

size_t TakeReachingScans(const uint32_t* met, size_t count, float* lanes, const float* scan_sums,
                         const float* query_sums, const float* reach, ReachingScan* out) {
#if defined(FABLOC_KNN_LANES_AVX2)
  if (UseAvx2()) return TakeReachingAvx2(met, count, lanes, scan_sums, query_sums, reach, out);
#endif
  return TakeReachingScalar(met, count, lanes, scan_sums, query_sums, reach, out);
}

}  // namespace fabloc
