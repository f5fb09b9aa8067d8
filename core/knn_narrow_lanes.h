// The kNN search's narrow accumulators (knn.cc), for a query at several RSSI shifts: per training
// scan, eight 16-bit fixed-point lanes, one per shift (16 bytes a scan, half of the float lanes'
// 32), so that a block's sums stay in L1. A query's values and the postings' values are quantized
// up, at a scale the query chooses: each term min(q, b) enters as an integer at least min(q, b)
// scale and at most one above it (to within the float rounding of b scale), so that a lane bounds
// the scan's share M with the query from above and approximates it within the query's terms /
// scale. The adds saturate; a lane at kNarrowLaneFull (full, or sums that would have passed it)
// always reaches, so saturation only ever lets more scans through. SSE4.1 where the processor has
// it (chosen at run time, with knn_lanes.h's UseKnnLaneKernel), else a scalar loop; both give the
// same bits.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/knn_lanes.h"

namespace fabloc {

inline constexpr uint16_t kNarrowLaneFull = 65535;

// A value quantized at `scale` (0 < scale <= 2^23, value in [0, 1]): floor(value * scale, taken in
// floats) + 1, at most kNarrowLaneFull; at least value * scale taken exactly.
uint16_t NarrowLaneValue(float value, float scale);

// For each posting i in [0, count): lanes[scans[i] * 8 + j] += min(query[j], NarrowLaneValue(values[i],
// scale)) for j in [0, 8), saturating at kNarrowLaneFull. A scan whose lane 0 was 0 before is
// appended to `met` (query lane 0 must be positive, so that lane 0 is nonzero once met). Returns
// how many were appended. `lanes` is 16-byte aligned.
size_t AddMinToNarrowLanes(const uint32_t* scans, const float* values, size_t count, const uint16_t* query,
                           float scale, uint16_t* lanes, uint32_t* met);

// For each scan s of met[0 .. count): the shifts j where L = lanes[s * 8 + j] is kNarrowLaneFull or
// 2 L (1 + 2^-18) >= reach[j] * (query_sums[j] + scan_sums[s]), evaluated in floats (`reach` is
// in the lanes' scale; the factor covers the float rounding, as in TakeReachingScans). Those scans
// are written to `out` with those shifts and their lanes as floats; every lane of every scan of met
// is zeroed. Returns how many were written.
size_t TakeReachingNarrowScans(const uint32_t* met, size_t count, uint16_t* lanes, const float* scan_sums,
                               const float* query_sums, const float* reach, ReachingScan* out);

}  // namespace fabloc
