// The kNN search's accumulators (knn.cc): per training scan, eight float lanes, one per RSSI shift
// of the query, summing min(q, b) over the access points the scan shares with the query, and the
// pass that picks the scans whose sums can still put them among the k nearest at some shift. These
// two loops are most of a query's cost, so they run eight lanes at once: with AVX2 where the
// processor has it (chosen at run time; the build targets x86-64-v2), else a scalar loop. Both give
// the same bits: lane by lane the same float operations in the same order, and no fused
// multiply-add. A query at one shift has a one-float-per-scan layout of its own (AddMinToLane,
// TakeReachingScansAtOneShift), whose sums and test are lane 0's bit for bit.
#pragma once

#include <cstddef>
#include <cstdint>

namespace fabloc {

inline constexpr size_t kKnnLanes = 8;

enum class KnnLaneKernel {
  kBest,    // AVX2 where the processor has it, else scalar
  kScalar,  // the scalar loop everywhere
};

// The kernel the calls below use from now on, in every thread (default kBest): for tests and
// benchmarks that compare the two.
void UseKnnLaneKernel(KnnLaneKernel kernel);

// For each posting i in [0, count): lanes[scans[i] * 8 + j] += min(query[j], values[i]) for j in
// [0, 8). A scan whose lane 0 was 0 before is appended to `met` (values and query lane 0 must be
// positive, so that lane 0 is nonzero once met). Returns how many were appended. `lanes` is
// 32-byte aligned.
size_t AddMinToLanes(const uint32_t* scans, const float* values, size_t count, const float* query, float* lanes,
                     uint32_t* met);

// One scan whose sums may reach at some shift: the lanes it had and the shifts where it may
// (bit j: shift j).
struct ReachingScan {
  uint32_t scan;
  uint32_t shifts;
  float lanes[kKnnLanes];
};

// AddMinToLanes for a query at one shift: lane[scans[i]] += min(query, values[i]), one float per
// scan (a cache line holds sixteen scans, where the eight-lane layout holds two), the
// same float operations as lane 0 of AddMinToLanes. A scan whose lane was 0 before is appended to
// `met`.
size_t AddMinToLane(const uint32_t* scans, const float* values, size_t count, float query, float* lane,
                    uint32_t* met);

// For each scan s of met[0 .. count): whether, at some shift j, 2 M (1 + 2^-18) >= reach[j] *
// (query_sums[j] + scan_sums[s]) with M = lanes[s * 8 + j], evaluated in floats. Those scans are
// written to `out` with the shifts where it holds (the factor covers the float rounding: the test
// holds wherever the same test taken exactly holds); every lane of every scan of met is zeroed.
// Returns how many were written.
size_t TakeReachingScans(const uint32_t* met, size_t count, float* lanes, const float* scan_sums,
                         const float* query_sums, const float* reach, ReachingScan* out);

// TakeReachingScans for one shift over AddMinToLane's lanes (one float per scan): the same test,
// evaluated as lane 0 of it; a scan written has shifts 1 and its sum in lanes[0].
size_t TakeReachingScansAtOneShift(const uint32_t* met, size_t count, float* lane, const float* scan_sums,
                                   float query_sum, float reach, ReachingScan* out);

}  // namespace fabloc
