// Tests of the kNN search's eight-lane accumulators (core/knn_lanes.h): the AVX2 and the scalar
// kernel give the same bits, the sums are the lane-by-lane sums of min(q, b), scans are listed
// once when first met, and the reaching test lets through every scan whose exact test holds, even
// at the threshold itself.
#include "core/knn_lanes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <vector>

namespace fabloc {
namespace {

struct AlignedLanes {
  explicit AlignedLanes(size_t scans)
      : data(static_cast<float*>(::operator new[](scans * kKnnLanes * sizeof(float), std::align_val_t(64)))),
        size(scans * kKnnLanes) {
    std::fill_n(data, size, 0.0f);
  }
  ~AlignedLanes() { ::operator delete[](data, std::align_val_t(64)); }
  float* data;
  size_t size;
};

// Restores the default kernel when a test ends, whatever it chose.
class KnnLanesTest : public ::testing::Test {
 protected:
  ~KnnLanesTest() override { UseKnnLaneKernel(KnnLaneKernel::kBest); }
};

struct Postings {
  std::vector<uint32_t> scans;
  std::vector<float> values;
};

// Postings on `scans` scans, some scans met many times, values across the powed range (down to
// the least normal float) and repeated values.
Postings RandomPostings(std::mt19937& rng, size_t count, uint32_t scans) {
  Postings p;
  std::uniform_int_distribution<uint32_t> scan(0, scans - 1);
  std::uniform_real_distribution<float> value(0.0f, 1.0f);
  for (size_t i = 0; i < count; ++i) {
    p.scans.push_back(i % 7 == 0 ? 3 : scan(rng));
    const float v = value(rng);
    p.values.push_back(i % 11 == 0 ? std::numeric_limits<float>::min() : i % 5 == 0 ? 0.25f : std::max(v, 1e-30f));
  }
  return p;
}

std::vector<float> RandomQuery(std::mt19937& rng) {
  std::uniform_real_distribution<float> value(1e-6f, 1.0f);
  std::vector<float> q(kKnnLanes);
  for (float& v : q) v = value(rng);
  q[5] = 0.25f;  // ties with the repeated posting value
  return q;
}

TEST_F(KnnLanesTest, AddMinSumsTheLeastOfQueryAndValueLaneByLaneAndListsEachScanOnce) {
  std::mt19937 rng(5);
  constexpr uint32_t kScans = 300;
  const Postings p = RandomPostings(rng, 2000, kScans);
  const std::vector<float> q = RandomQuery(rng);
  for (KnnLaneKernel kernel : {KnnLaneKernel::kBest, KnnLaneKernel::kScalar}) {
    UseKnnLaneKernel(kernel);
    AlignedLanes lanes(kScans);
    std::vector<uint32_t> met(kScans + 1);
    // In two calls: a scan met in the first is not listed again in the second.
    const size_t half = p.scans.size() / 2;
    size_t count = AddMinToLanes(p.scans.data(), p.values.data(), half, q.data(), lanes.data, met.data());
    count += AddMinToLanes(p.scans.data() + half, p.values.data() + half, p.scans.size() - half, q.data(),
                           lanes.data, met.data() + count);
    std::vector<float> want(kScans * kKnnLanes, 0.0f);
    std::vector<uint32_t> want_met;
    for (size_t i = 0; i < p.scans.size(); ++i) {
      float* m = want.data() + p.scans[i] * kKnnLanes;
      if (m[0] == 0.0f) want_met.push_back(p.scans[i]);
      for (size_t j = 0; j < kKnnLanes; ++j) m[j] += q[j] < p.values[i] ? q[j] : p.values[i];
    }
    ASSERT_EQ(count, want_met.size());
    EXPECT_EQ(std::vector<uint32_t>(met.begin(), met.begin() + static_cast<ptrdiff_t>(count)), want_met);
    EXPECT_EQ(std::memcmp(lanes.data, want.data(), want.size() * sizeof(float)), 0);
  }
}

// The one-shift layout (one float per scan) sums each lane j exactly as lane j of the eight: the
// same bits, the same scans met in the same order.
TEST_F(KnnLanesTest, OneShiftAddMinGivesTheBitsOfEachLaneOfTheEight) {
  std::mt19937 rng(6);
  constexpr uint32_t kScans = 300;
  const Postings p = RandomPostings(rng, 2000, kScans);
  const std::vector<float> q = RandomQuery(rng);
  AlignedLanes lanes(kScans);
  std::vector<uint32_t> met(kScans + 1);
  const size_t count = AddMinToLanes(p.scans.data(), p.values.data(), p.scans.size(), q.data(), lanes.data, met.data());
  for (size_t j = 0; j < kKnnLanes; ++j) {
    std::vector<float> lane(kScans, 0.0f);
    std::vector<uint32_t> lane_met(kScans + 1);
    const size_t half = p.scans.size() / 2;
    size_t lane_count = AddMinToLane(p.scans.data(), p.values.data(), half, q[j], lane.data(), lane_met.data());
    lane_count += AddMinToLane(p.scans.data() + half, p.values.data() + half, p.scans.size() - half, q[j],
                               lane.data(), lane_met.data() + lane_count);
    ASSERT_EQ(lane_count, count) << "lane " << j;
    EXPECT_TRUE(std::equal(met.begin(), met.begin() + static_cast<ptrdiff_t>(count), lane_met.begin())) << "lane " << j;
    for (uint32_t s = 0; s < kScans; ++s) {
      EXPECT_EQ(std::memcmp(&lane[s], lanes.data + s * kKnnLanes + j, sizeof(float)), 0) << "lane " << j << " scan " << s;
    }
  }
}

// Lanes summed from random postings, and per lane a reach from tight to loose, some exactly at a
// scan's threshold.
struct ReachingCase {
  std::vector<float> lanes;
  std::vector<float> scan_sums;
  std::vector<float> query_sums;
  std::vector<float> reach;
  std::vector<uint32_t> met;
};

ReachingCase RandomReachingCase(std::mt19937& rng, uint32_t scans) {
  ReachingCase c;
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  c.lanes.resize(scans * kKnnLanes);
  c.scan_sums.resize(scans);
  c.query_sums.resize(kKnnLanes);
  c.reach.resize(kKnnLanes);
  for (float& q : c.query_sums) q = 1.0f + 20.0f * unit(rng);
  for (uint32_t s = 0; s < scans; ++s) {
    c.scan_sums[s] = 0.5f + 20.0f * unit(rng);
    for (size_t j = 0; j < kKnnLanes; ++j) c.lanes[s * kKnnLanes + j] = unit(rng) * std::min(c.scan_sums[s], c.query_sums[j]);
    c.met.push_back(s);
  }
  for (size_t j = 0; j < kKnnLanes; ++j) c.reach[j] = 0.9f * unit(rng);
  c.reach[7] = std::numeric_limits<float>::infinity();  // a lane past the shifts: none reaches
  // Scan 0 exactly at lane 2's threshold (taken in doubles): 2 M = reach (Q + B).
  const double threshold = static_cast<double>(c.reach[2]) * (static_cast<double>(c.query_sums[2]) + c.scan_sums[0]);
  c.lanes[2] = static_cast<float>(threshold / 2.0);
  c.reach[2] = static_cast<float>(2.0 * c.lanes[2] / (static_cast<double>(c.query_sums[2]) + c.scan_sums[0]));
  return c;
}

// With lane 6's reach at -infinity every scan is written; at +infinity, only those whose test
// holds somewhere (taken in doubles), or falls short by no more than the float rounding.
TEST_F(KnnLanesTest, ReachingScansAreThoseWhoseExactTestHoldsAndTheKernelsAgree) {
  std::mt19937 rng(9);
  constexpr uint32_t kScans = 500;
  ReachingCase c = RandomReachingCase(rng, kScans);
  for (float lane_6_reach : {-std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity()}) {
    c.reach[6] = lane_6_reach;
    std::vector<std::vector<ReachingScan>> by_kernel;
    for (KnnLaneKernel kernel : {KnnLaneKernel::kBest, KnnLaneKernel::kScalar}) {
      UseKnnLaneKernel(kernel);
      AlignedLanes lanes(kScans);
      std::copy(c.lanes.begin(), c.lanes.end(), lanes.data);
      std::vector<ReachingScan> out(kScans);
      const size_t written = TakeReachingScans(c.met.data(), kScans, lanes.data, c.scan_sums.data(),
                                               c.query_sums.data(), c.reach.data(), out.data());
      out.resize(written);
      EXPECT_TRUE(std::all_of(lanes.data, lanes.data + lanes.size, [](float v) { return v == 0.0f; }));
      size_t at = 0;
      for (uint32_t s = 0; s < kScans; ++s) {
        uint32_t holds = 0, near = 0;  // the shifts where the test holds in doubles, or nearly
        for (size_t j = 0; j < kKnnLanes; ++j) {
          const double have = 2.0 * c.lanes[s * kKnnLanes + j];
          const double need = static_cast<double>(c.reach[j]) * (static_cast<double>(c.query_sums[j]) + c.scan_sums[s]);
          holds |= static_cast<uint32_t>(have >= need) << j;
          near |= static_cast<uint32_t>(have * (1.0 + 1e-5) >= need) << j;
        }
        const bool was_written = at < out.size() && out[at].scan == s;
        if (!was_written) {
          EXPECT_EQ(holds, 0u) << "scan " << s << " not written; its test holds at shifts " << holds;
          continue;
        }
        EXPECT_EQ(out[at].shifts & holds, holds) << "scan " << s;
        EXPECT_EQ(out[at].shifts & ~near, 0u) << "scan " << s;
        EXPECT_EQ(std::memcmp(out[at].lanes, c.lanes.data() + s * kKnnLanes, sizeof(out[at].lanes)), 0);
        ++at;
      }
      EXPECT_EQ(at, out.size());
      ASSERT_FALSE(out.empty());
      ASSERT_EQ(out[0].scan, 0u);
      EXPECT_NE(out[0].shifts & (1u << 2), 0u) << "the scan at the threshold itself";
      if (lane_6_reach < 0.0f) {
        EXPECT_EQ(out.size(), kScans);
      }
      by_kernel.push_back(out);
    }
    ASSERT_EQ(by_kernel[0].size(), by_kernel[1].size());
    for (size_t i = 0; i < by_kernel[0].size(); ++i) {
      EXPECT_EQ(by_kernel[0][i].scan, by_kernel[1][i].scan);
      EXPECT_EQ(by_kernel[0][i].shifts, by_kernel[1][i].shifts) << "scan " << by_kernel[0][i].scan;
    }
  }
}

// The one-shift test, given lane j's sums, query sum and reach, writes exactly the scans whose bit j
// the eight-lane test sets, with their sums, and zeroes the lane (lane 2 has a scan at the threshold).
TEST_F(KnnLanesTest, OneShiftReachingScansAreThoseOfEachLaneOfTheEight) {
  std::mt19937 rng(10);
  constexpr uint32_t kScans = 500;
  ReachingCase c = RandomReachingCase(rng, kScans);
  c.reach[6] = -std::numeric_limits<float>::infinity();
  AlignedLanes lanes(kScans);
  std::copy(c.lanes.begin(), c.lanes.end(), lanes.data);
  std::vector<ReachingScan> all(kScans);
  all.resize(TakeReachingScans(c.met.data(), kScans, lanes.data, c.scan_sums.data(), c.query_sums.data(),
                               c.reach.data(), all.data()));
  for (size_t j = 0; j < kKnnLanes; ++j) {
    std::vector<float> lane(kScans);
    for (uint32_t s = 0; s < kScans; ++s) lane[s] = c.lanes[s * kKnnLanes + j];
    std::vector<ReachingScan> out(kScans);
    out.resize(TakeReachingScansAtOneShift(c.met.data(), kScans, lane.data(), c.scan_sums.data(), c.query_sums[j],
                                           c.reach[j], out.data()));
    EXPECT_TRUE(std::all_of(lane.begin(), lane.end(), [](float v) { return v == 0.0f; }));
    std::vector<uint32_t> want, got;
    for (const ReachingScan& r : all) {
      if (r.shifts >> j & 1) want.push_back(r.scan);
    }
    for (const ReachingScan& r : out) {
      got.push_back(r.scan);
      EXPECT_EQ(r.shifts, 1u);
      EXPECT_EQ(std::memcmp(&r.lanes[0], c.lanes.data() + r.scan * kKnnLanes + j, sizeof(float)), 0);
    }
    EXPECT_EQ(got, want) << "lane " << j;
    if (j == 2) {
      ASSERT_FALSE(got.empty());
      EXPECT_EQ(got[0], 0u) << "the scan at the threshold itself";
    }
  }
}

}  // namespace
}  // namespace fabloc
