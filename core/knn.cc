// Weighted kNN fingerprinting with powed RSSI and Sorensen distance; see knn.h.
//
// With a query q and a training scan b (sums Q and B), Sorensen's distance is
//   d = sum_i |q_i - b_i| / (Q + B) = 1 - 2 M / (Q + B),  M = sum_{i heard by both} min(q_i, b_i),
// so only scans sharing an access point with the query can be nearer than 1. The search is exact,
// and takes every RSSI shift of the query at once (LocalizeAtBestShift; Localize is one shift). It
// adds M term by term: for each access point of the query, its postings (the scans that heard it,
// in scan order) add min(q_i, b_i) at every shift into the scan's eight float lanes, one per shift
// (knn_lanes.h: AVX2 where there is, else scalar; a scan's lanes are 32 bytes); at one shift alone
// (Localize, and a site whose fitted gain range is 0) into one float per scan, the same bits as
// lane 0 of the eight in an eighth of the memory, so that a block's sums stay in L1. The scans are
// taken in blocks whose lanes stay in cache, the blocks whose loudest readings can share most with
// the query first; a block is skipped when even those put all its scans beyond the bound below at
// every shift. Per shift, a scan's lanes give an approximate distance within a proven error e of
// its exact one (the float rounding of the terms and sums, about 1e-7 per access point), so the
// k-th least exact distance is within e of the k-th least approximate one, a_k: a scan whose
// approximate distance exceeds a_k + 2 e is farther than the k nearest. The scans met are tested
// against that bound (taken at a_k so far, which only falls) as each block ends, eight shifts in
// one test, and those left, some tens a query, are scored exactly
// in doubles from their own readings: the k nearest, their distances, their order (ties: the lower
// scan index, as with a full sort), the mean distances and so the best shift are those of a full
// pass over every scan, bit for bit. Scans sharing no access point are at distance exactly 1 and
// enter, lowest index first, only when the bound reaches 1.
//
// At one shift, once the bound is set, a block's least promising access points of the query (the
// least min(q, block peak)) are left out of it while together they could add at most half of what a
// scan needs to come within the bound: a scan hearing only them is beyond it, and each scan met
// through the others is credited with their most (rounded up) before the lanes' test; the lanes then
// bound its distance from below rather than approximate it, so a scan that passes is scored exactly
// on the spot and its exact distance feeds the bound (its error is 0). At several shifts this did
// not pay (docs/speed-history.md), nor did 16-bit lanes (16 bytes a scan, in L1): the adds are not
// held back by the float lanes' memory.
//
// This replaced a document-at-a-time search (postings strongest first, each scan met scored
// exactly from its readings, bounds pruning what could no longer enter, the shifts after the first
// cut at a ceiling above the first's mean distance): it met fewer postings but scored thousands of
// scans exactly per query, at five shifts. For one shift alone it was faster than the eight lanes,
// not than the one-float lanes (docs/speed-history.md).
#include "core/knn.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <new>
#include <span>
#include <string_view>
#include <utility>

#include "core/knn_lanes.h"
#include "core/query_scratch.h"

namespace fabloc {
namespace {

// The approximate distances' error bound is widened by this margin: the exact distances and the
// approximate ones are both computed in doubles, whose rounding (about 1e-16) must never leave out
// a scan that ties or wins.
constexpr double kPruneMargin = 1e-9;
// Scans per block of the search: their lanes (32 bytes a scan) stay in the processor's cache while
// the block's postings are added. The scans met are tested in chunks of kReachingChunk, the bounds
// tightened between chunks. Speed settings, chosen on localize_bench: the answers do not depend on
// them.
constexpr size_t kBlockScans = 2048;
constexpr size_t kReachingChunk = 64;
// At one shift, a block's least promising access points are left out while together they could add
// at most this share of what a scan needs to come within the bound (knn.cc's top comment). A speed
// setting (0.25, 0.5 and 1 tried on localize_bench's RawKnn, UJIIndoorLoc and WiFine).
constexpr double kLeftOutShareOfReach = 0.5;

struct AlignedDelete {
  void operator()(float* p) const { ::operator delete[](p, std::align_val_t(64)); }
};

struct Neighbour {
  double distance;
  uint32_t scan;
  bool operator<(const Neighbour& o) const {
    return distance < o.distance || (distance == o.distance && scan < o.scan);
  }
};

// A reading of the query on a known access point.
struct KnownReading {
  uint32_t ap;
  double rssi_dbm;
};

// A neighbour's weight in the votes and the position.
double NeighbourWeight(double distance) { return 1.0 / (distance + 1e-6); }

// The mean distance of the k nearest (`nearest`, nearest first), summed nearest first.
double MeanDistance(const std::vector<Neighbour>& nearest) {
  double sum = 0.0;
  for (const Neighbour& n : nearest) sum += n.distance;
  return nearest.empty() ? 1.0 : sum / static_cast<double>(nearest.size());
}

// Checks a scan's readings for non-finite RSSI and duplicate BSSIDs; `what` names the scan.
Status ValidateReadings(const std::vector<Reading>& readings, const std::string& what) {
  for (const Reading& r : readings) {
    if (!std::isfinite(r.rssi_dbm)) {
      return Status::InvalidArgument(what + ": the reading for BSSID \"" + r.bssid + "\" has a non-finite RSSI");
    }
  }
  std::vector<std::string_view> names;
  names.reserve(readings.size());
  for (const Reading& r : readings) names.emplace_back(r.bssid);
  std::sort(names.begin(), names.end());
  auto dup = std::adjacent_find(names.begin(), names.end());
  if (dup != names.end()) {
    return Status::InvalidArgument(what + ": BSSID \"" + std::string(*dup) + "\" appears more than once");
  }
  return Status::Ok();
}

// Picks the label with the largest total weight; ties go to the label met first (the nearest).
template <typename LabelOf>
int32_t WeightedVote(const std::vector<Neighbour>& neighbours, const std::vector<double>& weights, LabelOf label_of) {
  static const QueryScratch<std::vector<std::pair<int32_t, double>>> totals_slot;
  std::vector<std::pair<int32_t, double>>& totals = totals_slot.Get();
  totals.clear();
  for (size_t i = 0; i < neighbours.size(); ++i) {
    const auto labelled = label_of(neighbours[i].scan);
    if (!labelled.first) continue;
    const int32_t label = labelled.second;  // not a structured binding: clang 14 cannot capture those
    auto it = std::find_if(totals.begin(), totals.end(), [&](const auto& t) { return t.first == label; });
    if (it == totals.end()) {
      totals.emplace_back(label, weights[i]);
    } else {
      it->second += weights[i];
    }
  }
  size_t best = 0;
  for (size_t i = 1; i < totals.size(); ++i) {
    if (totals[i].second > totals[best].second) best = i;
  }
  return totals[best].first;
}

}  // namespace

double PowedRssi(double rssi_dbm, double min_rssi_dbm, double beta) {
  const double r = std::clamp(rssi_dbm, min_rssi_dbm, 0.0);
  return std::pow((r - min_rssi_dbm + 1.0) / (-min_rssi_dbm + 1.0), beta);
}

struct KnnLocalizer::Impl {
  KnnOptions options;
  Vocabulary vocabulary;
  // Per access point a, the scans that heard it in scan order, split at the blocks' bounds (block b:
  // scans [b * kBlockScans, (b + 1) * kBlockScans)): ap_blocks[ap_block_offsets[a] ..
  // ap_block_offsets[a + 1]) are its blocks where it was heard, in block order, each with its
  // postings posting_scans/values[start .. the next entry's start) (an entry after the last closes it)
  // and their loudest value, which bounds what the block's scans share with a query. Only the
  // blocks where an access point is heard are kept, so that the index grows as the postings do
  // (a dense access points x blocks table grew with the square of the site). The values are at
  // least the least normal float, so that a scan's lane 0 is nonzero once met (knn_lanes.h), and
  // so a peak is positive.
  struct BlockPostings {
    uint32_t block = 0;
    uint32_t start = 0;
    float peak = 0.0f;
  };
  std::vector<uint32_t> ap_block_offsets;
  std::vector<BlockPostings> ap_blocks;
  size_t blocks = 0;
  std::vector<uint32_t> posting_scans;
  std::vector<float> posting_values;
  // Per scan s, its readings as heard, scan_readings[scan_spans[s].begin .. end), and the sum of
  // their powed values: each side by side in memory, as a scan scored reads them together. The sums
  // again in floats, for the lanes' test (knn_lanes.h).
  struct ScanSpan {
    uint32_t begin = 0;
    uint32_t end = 0;
    double sum = 0.0;
  };
  struct ScanReading {
    uint32_t ap;
    float value;
  };
  std::vector<ScanSpan> scan_spans;
  std::vector<ScanReading> scan_readings;
  std::vector<float> scan_sums;
  std::vector<Location> locations;

  double Powed(double rssi_dbm) const { return PowedRssi(rssi_dbm, options.min_rssi_dbm, options.beta); }
  // The query's known access points (in reading order) and its count of unknown BSSIDs; names what
  // is wrong.
  Status Known(const std::vector<Reading>& readings, std::vector<KnownReading>* known, int32_t* unknown) const;
  // The best of `shifts` (dB added to every RSSI) for the query `known`: the first whose k nearest
  // scans have the least mean distance. The k nearest at shift j are nearest[j], nearest first.
  size_t Nearest(const std::vector<KnownReading>& known, std::span<const double> shifts,
                 std::vector<Neighbour>* nearest) const;
  // The k nearest at each of kShifts shifts (compiled per count, so that the loops over the shifts
  // unroll).
  template <size_t kShifts>
  void NearestAt(const std::vector<KnownReading>& known, const double* shift_dbs, std::vector<Neighbour>* nearest) const;
  // The exact distances of scan s to the query at each of kShifts shifts: query_value[a * kShifts + j]
  // is its powed value on access point a at shift j (0: not heard), query_sums[j] its sum.
  template <size_t kShifts>
  void Distances(uint32_t s, const double* query_value, const double* query_sums, double* out) const;
  // The answer whose k nearest are `nearest` (nearest first).
  KnnAnswer Answer(const std::vector<Neighbour>& nearest, int32_t unknown) const;
};

KnnLocalizer::KnnLocalizer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KnnLocalizer::~KnnLocalizer() = default;

StatusOr<std::unique_ptr<KnnLocalizer>> KnnLocalizer::Build(const std::vector<LabelledScan>& scans,
                                                            const KnnOptions& options) {
  if (options.k < 1) return Status::InvalidArgument("kNN: k must be at least 1, got " + std::to_string(options.k));
  if (!std::isfinite(options.min_rssi_dbm) || options.min_rssi_dbm >= 0.0) {
    return Status::InvalidArgument("kNN: min_rssi_dbm must be a finite negative number, got " +
                                   std::to_string(options.min_rssi_dbm));
  }
  if (!std::isfinite(options.beta) || options.beta <= 0.0) {
    return Status::InvalidArgument("kNN: beta must be a finite positive number, got " + std::to_string(options.beta));
  }
  if (scans.empty()) return Status::InvalidArgument("kNN: no training scans");
  if (scans.size() > UINT32_MAX) return Status::InvalidArgument("kNN: too many training scans");
  size_t readings = 0;
  for (size_t i = 0; i < scans.size(); ++i) {
    FABLOC_RETURN_IF_ERROR(ValidateReadings(scans[i].readings, "kNN training scan " + std::to_string(i)));
    readings += scans[i].readings.size();
  }
  if (readings > UINT32_MAX) return Status::InvalidArgument("kNN: too many training readings");

  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->vocabulary = VocabularyFromScans(scans);
  impl->scan_spans.resize(scans.size());
  impl->scan_readings.reserve(readings);
  impl->locations.reserve(scans.size());
  std::vector<uint32_t> heard(impl->vocabulary.size() + 1, 0);
  for (size_t s = 0; s < scans.size(); ++s) {
    Impl::ScanSpan& span = impl->scan_spans[s];
    span.begin = static_cast<uint32_t>(impl->scan_readings.size());
    for (const Reading& r : scans[s].readings) {
      const auto ap = static_cast<uint32_t>(impl->vocabulary.Find(r.bssid));
      const auto value = static_cast<float>(impl->Powed(r.rssi_dbm));
      impl->scan_readings.push_back(Impl::ScanReading{ap, value});
      span.sum += value;
      ++heard[ap + 1];
    }
    span.end = static_cast<uint32_t>(impl->scan_readings.size());
    impl->locations.push_back(scans[s].location);
  }
  for (size_t a = 0; a + 1 < heard.size(); ++a) heard[a + 1] += heard[a];
  const std::vector<uint32_t> ap_offsets = heard;
  impl->posting_scans.resize(readings);
  impl->posting_values.resize(readings);
  for (uint32_t s = 0; s < scans.size(); ++s) {
    for (uint32_t i = impl->scan_spans[s].begin; i < impl->scan_spans[s].end; ++i) {
      const uint32_t slot = heard[impl->scan_readings[i].ap]++;
      impl->posting_scans[slot] = s;
      impl->posting_values[slot] = std::max(impl->scan_readings[i].value, std::numeric_limits<float>::min());
    }
  }
  // The postings were laid in scan order; each access point's split at the blocks' bounds, counted
  // first so that the arrays take their exact sizes.
  impl->blocks = (scans.size() + kBlockScans - 1) / kBlockScans;
  const size_t aps = ap_offsets.size() - 1;
  auto starts_block = [&](size_t a, uint32_t i) {
    return i == ap_offsets[a] || impl->posting_scans[i] / kBlockScans != impl->posting_scans[i - 1] / kBlockScans;
  };
  size_t entries = 0;
  for (size_t a = 0; a < aps; ++a) {
    for (uint32_t i = ap_offsets[a]; i < ap_offsets[a + 1]; ++i) entries += starts_block(a, i);
  }
  impl->ap_block_offsets.reserve(aps + 1);
  impl->ap_blocks.reserve(entries + 1);
  impl->ap_block_offsets.push_back(0);
  for (size_t a = 0; a < aps; ++a) {
    for (uint32_t i = ap_offsets[a]; i < ap_offsets[a + 1]; ++i) {
      if (starts_block(a, i)) {
        impl->ap_blocks.push_back(
            Impl::BlockPostings{static_cast<uint32_t>(impl->posting_scans[i] / kBlockScans), i, 0.0f});
      }
      impl->ap_blocks.back().peak = std::max(impl->ap_blocks.back().peak, impl->posting_values[i]);
    }
    impl->ap_block_offsets.push_back(static_cast<uint32_t>(impl->ap_blocks.size()));
  }
  impl->ap_blocks.push_back(Impl::BlockPostings{static_cast<uint32_t>(impl->blocks), static_cast<uint32_t>(readings), 0.0f});
  impl->scan_sums.reserve(scans.size());
  for (const Impl::ScanSpan& span : impl->scan_spans) impl->scan_sums.push_back(static_cast<float>(span.sum));
  return std::unique_ptr<KnnLocalizer>(new KnnLocalizer(std::move(impl)));
}

Status KnnLocalizer::Impl::Known(const std::vector<Reading>& readings, std::vector<KnownReading>* known,
                                 int32_t* unknown) const {
  FABLOC_RETURN_IF_ERROR(ValidateReadings(readings, "scan"));
  known->clear();
  *unknown = 0;
  for (const Reading& r : readings) {
    const int32_t ap = vocabulary.Find(r.bssid);
    if (ap < 0) {
      ++*unknown;
      continue;
    }
    known->push_back(KnownReading{static_cast<uint32_t>(ap), r.rssi_dbm});
  }
  if (known->empty()) {
    return Status::InvalidArgument("scan: none of its " + std::to_string(readings.size()) +
                                   " BSSIDs is known to the site");
  }
  return Status::Ok();
}

template <size_t kShifts>
void KnnLocalizer::Impl::Distances(uint32_t s, const double* query_value, const double* query_sums, double* out) const {
  constexpr size_t shifts = kShifts;
  double overlap[kShifts] = {};  // per shift, the sum over shared access points of |q - b| - q - b
  const ScanSpan span = scan_spans[s];
  for (uint32_t i = span.begin; i < span.end; ++i) {
    // Where the query does not hear the access point (q = 0), the term is exactly +0: no branch.
    const double* q = query_value + static_cast<size_t>(scan_readings[i].ap) * shifts;
    const double b = scan_readings[i].value;
    for (size_t j = 0; j < shifts; ++j) overlap[j] += std::abs(q[j] - b) - q[j] - b;
  }
  for (size_t j = 0; j < shifts; ++j) {
    const double total = query_sums[j] + span.sum;
    out[j] = (total + overlap[j]) / total;
  }
}

template <size_t kShifts>
void KnnLocalizer::Impl::NearestAt(const std::vector<KnownReading>& known, const double* shift_dbs,
                                   std::vector<Neighbour>* nearest) const {
  // Query scratch, left as found after every query except `stamp`: the query's value per
  // access point and shift; per scan its lanes (zero but while its block is searched), and a stamp
  // marking the scans scored exactly with the index of their distances in `exact`.
  struct Scratch {
    std::vector<double> query_value;
    std::unique_ptr<float[], AlignedDelete> lanes;
    size_t lanes_size = 0;
    std::vector<uint32_t> stamp, scored_at;
    uint32_t generation = 0;
    std::vector<uint32_t> met;
    std::vector<float> query_lanes;
    std::vector<double> exact;
    std::vector<ReachingScan> reaching = std::vector<ReachingScan>(kReachingChunk);
    std::vector<std::pair<double, uint32_t>> candidates[kShifts];
    std::vector<double> kept[kShifts];
  };
  static const QueryScratch<Scratch> scratch_slot;
  Scratch& scratch = scratch_slot.Get();
  std::vector<double>& query_value = scratch.query_value;
  std::unique_ptr<float[], AlignedDelete>& lanes = scratch.lanes;
  size_t& lanes_size = scratch.lanes_size;
  std::vector<uint32_t>& stamp = scratch.stamp;
  std::vector<uint32_t>& scored_at = scratch.scored_at;
  uint32_t& generation = scratch.generation;
  std::vector<uint32_t>& met = scratch.met;
  std::vector<float>& query_lanes = scratch.query_lanes;
  std::vector<double>& exact = scratch.exact;
  std::vector<ReachingScan>& reaching = scratch.reaching;
  auto& candidates = scratch.candidates;
  auto& kept = scratch.kept;
  const size_t n = locations.size();
  constexpr size_t shifts = kShifts;
  if (query_value.size() < vocabulary.size() * shifts) query_value.resize(vocabulary.size() * shifts, 0.0);
  if (lanes_size < n * kKnnLanes) {
    lanes.reset(static_cast<float*>(::operator new[](n * kKnnLanes * sizeof(float), std::align_val_t(64))));
    std::fill_n(lanes.get(), n * kKnnLanes, 0.0f);
    lanes_size = n * kKnnLanes;
  }
  if (stamp.size() < n) {
    stamp.resize(n, 0);
    scored_at.resize(n, 0);
  }
  if (met.size() < n + 1) met.resize(n + 1);
  if (++generation == 0) {
    std::fill(stamp.begin(), stamp.end(), 0);
    generation = 1;
  }
  // The query's values and sums per shift, the sums in reading order as Localize of a shifted copy
  // adds them; in the lanes, the values rounded up to floats (and to at least the least normal
  // float), so that each term min(q, b) is at least its exact value less that least normal.
  const size_t terms = known.size();
  double query_sum[kShifts] = {};
  query_lanes.assign(terms * kKnnLanes, 0.0f);
  for (size_t i = 0; i < terms; ++i) {
    double* value = query_value.data() + static_cast<size_t>(known[i].ap) * shifts;
    for (size_t j = 0; j < shifts; ++j) {
      value[j] = Powed(known[i].rssi_dbm + shift_dbs[j]);
      query_sum[j] += value[j];
      float above = static_cast<float>(value[j]);
      if (static_cast<double>(above) < value[j]) above = std::nextafter(above, std::numeric_limits<float>::infinity());
      query_lanes[i * kKnnLanes + j] = std::max(above, std::numeric_limits<float>::min());
    }
  }
  // Per shift, `error` bounds how far a scan's distance from its lanes, 1 - 2 M / (Q + B), lies
  // from its exact one: each of the n <= terms terms rounds up by at most a float epsilon of
  // itself (or a least normal float), and each of the n additions by half an epsilon of the sum,
  // so |M - exact M| <= (terms + 1) epsilon M + 2 terms least-normal, and 2 M / (Q + B) <= 1. The
  // margin covers the rounding of the doubles.
  double error[kShifts], bound[kShifts];
  float query_sums[kKnnLanes], reach[kKnnLanes];
  for (size_t j = 0; j < kKnnLanes; ++j) {
    query_sums[j] = 1.0f;
    reach[j] = std::numeric_limits<float>::infinity();  // the lanes past the shifts never reach
  }
  const size_t k = std::min(static_cast<size_t>(options.k), n);
  for (size_t j = 0; j < shifts; ++j) {
    error[j] = static_cast<double>(terms + 2) * std::numeric_limits<float>::epsilon() +
               4.0 * static_cast<double>(terms + 1) * std::numeric_limits<float>::min() / query_sum[j] + kPruneMargin;
    bound[j] = std::numeric_limits<double>::infinity();
    query_sums[j] = static_cast<float>(query_sum[j]);
    reach[j] = -std::numeric_limits<float>::infinity();
    candidates[j].clear();
    kept[j].clear();  // max-heap: the k least approximate distances so far, the largest on top
  }
  // Block by block (so that its lanes stay in cache), every posting of the query's access points
  // into the lanes; then the scans met whose lanes may put them within `bound` of the k-th least
  // approximate distance so far, at some shift, become candidates there.
  // The blocks whose scans can share most with the query first (at the first shift), so that the
  // bounds fall early; a block is skipped when even its peaks put every scan of it farther than
  // the bound at every shift: a scan sharing at most U (M <= U, M <= B) is at distance at least
  // 1 - 2 U / (Q + U).
  // Per block b and term i, term_peaks[b * terms + i]: the loudest value of the term's access point
  // in the block (0: not heard there), and where it is, term_blocks[b * terms + i], its entry in
  // ap_blocks; filled from the access points' blocks, per query.
  static const QueryScratch<std::vector<std::pair<double, uint32_t>>> block_order_slot;
  std::vector<std::pair<double, uint32_t>>& block_order = block_order_slot.Get();
  static const QueryScratch<std::vector<double>> block_reach_slot;
  std::vector<double>& block_reach = block_reach_slot.Get();
  static const QueryScratch<std::vector<float>> term_peaks_slot;
  std::vector<float>& term_peaks = term_peaks_slot.Get();
  static const QueryScratch<std::vector<uint32_t>> term_blocks_slot;
  std::vector<uint32_t>& term_blocks = term_blocks_slot.Get();
  block_order.clear();
  block_reach.assign(blocks * shifts, 0.0);
  term_peaks.assign(blocks * terms, 0.0f);
  if (term_blocks.size() < blocks * terms) term_blocks.resize(blocks * terms);
  for (size_t i = 0; i < terms; ++i) {
    // Term by term, as the terms a block does not hear add exactly 0.
    for (uint32_t e = ap_block_offsets[known[i].ap]; e < ap_block_offsets[known[i].ap + 1]; ++e) {
      const size_t b = ap_blocks[e].block;
      const double peak = ap_blocks[e].peak;
      term_peaks[b * terms + i] = ap_blocks[e].peak;
      term_blocks[b * terms + i] = e;
      double* reachable = block_reach.data() + b * shifts;
      for (size_t j = 0; j < shifts; ++j) reachable[j] += std::min(static_cast<double>(query_lanes[i * kKnnLanes + j]), peak);
    }
  }
  for (size_t b = 0; b < blocks; ++b) {
    if (block_reach[b * shifts] > 0.0) block_order.emplace_back(-block_reach[b * shifts], static_cast<uint32_t>(b));
  }
  std::sort(block_order.begin(), block_order.end());
  // At one shift, marks in term_left_out the terms left out of block b, least promising (the least
  // min(q, peak)) first, while all of them together could add at most half of what a scan needs to
  // come within the bound (a scan hearing only them is then beyond it), and sets `allowance` to that
  // sum (widened like the block's own test, rounded up); returns how many. None before the bound is
  // set, and none at several shifts (there it did not pay: docs/speed-history.md).
  static const QueryScratch<std::vector<std::pair<double, uint32_t>>> term_order_slot;
  std::vector<std::pair<double, uint32_t>>& term_order = term_order_slot.Get();
  static const QueryScratch<std::vector<char>> term_left_out_slot;
  std::vector<char>& term_left_out = term_left_out_slot.Get();
  term_left_out.assign(terms, 0);
  float allowance = 0.0f;
  const double widening = 1.0 + static_cast<double>(terms + 2) * std::numeric_limits<float>::epsilon();
  auto leave_out_least_promising = [&](size_t b) -> size_t {
    std::fill(term_left_out.begin(), term_left_out.end(), 0);
    if (kShifts > 1 || !(bound[0] < 1.0)) return 0;
    term_order.clear();
    for (size_t i = 0; i < terms; ++i) {
      const double peak = term_peaks[b * terms + i];
      term_order.emplace_back(std::min(static_cast<double>(query_lanes[i * kKnnLanes]), peak), static_cast<uint32_t>(i));
    }
    std::sort(term_order.begin(), term_order.end());
    double sum = 0.0;
    size_t count = 0;
    for (; count < terms; ++count) {
      const double u = (sum + term_order[count].first) * widening / kLeftOutShareOfReach;
      if (!(1.0 - 2.0 * u / (query_sum[0] + u) > bound[0])) break;
      sum += term_order[count].first;
      term_left_out[term_order[count].second] = 1;
    }
    const double most = sum * widening;
    allowance = static_cast<float>(most);
    if (static_cast<double>(allowance) < most) allowance = std::nextafter(allowance, std::numeric_limits<float>::infinity());
    return count;
  };
  size_t met_count = 0;
  for (const auto& [unused, b] : block_order) {
    bool hopeless = true;
    for (size_t j = 0; j < shifts; ++j) {
      const double u = block_reach[b * shifts + j] * (1.0 + static_cast<double>(terms + 2) * std::numeric_limits<float>::epsilon());
      hopeless &= 1.0 - 2.0 * u / (query_sum[j] + u) > bound[j];
    }
    if (hopeless) continue;
    // The postings of the access points left out are not added; the scans met are credited with
    // `allowance` instead, and scored exactly if they still reach.
    const size_t block_met = met_count;
    const size_t left_out = leave_out_least_promising(b);
    for (size_t i = 0; i < terms; ++i) {
      if (term_left_out[i] || term_peaks[b * terms + i] == 0.0f) continue;
      const BlockPostings* entry = ap_blocks.data() + term_blocks[b * terms + i];
      const uint32_t* scans = posting_scans.data() + entry[0].start;
      const float* values = posting_values.data() + entry[0].start;
      const uint32_t count = entry[1].start - entry[0].start;
      if constexpr (kShifts == 1) {
        met_count += AddMinToLane(scans, values, count, query_lanes[i * kKnnLanes], lanes.get(), met.data() + met_count);
      } else {
        met_count += AddMinToLanes(scans, values, count, query_lanes.data() + i * kKnnLanes, lanes.get(),
                                   met.data() + met_count);
      }
    }
    if constexpr (kShifts == 1) {
      if (left_out > 0) {
        for (size_t m = block_met; m < met_count; ++m) lanes[met[m]] += allowance;
      }
    }
    for (size_t from = block_met; from < met_count; from += kReachingChunk) {
      const size_t count = std::min(kReachingChunk, met_count - from);
      size_t found = 0;
      if constexpr (kShifts == 1) {
        found = TakeReachingScansAtOneShift(met.data() + from, count, lanes.get(), scan_sums.data(), query_sums[0],
                                            reach[0], reaching.data());
      } else {
        found = TakeReachingScans(met.data() + from, count, lanes.get(), scan_sums.data(), query_sums, reach,
                                  reaching.data());
      }
      for (size_t r = 0; r < found; ++r) {
        const ReachingScan& scan = reaching[r];
        const double scan_sum = scan_spans[scan.scan].sum;
        // With access points left out, the lanes hold a bound, not an approximation: the exact
        // distances stand in for the approximate ones (their error is 0).
        double scored_exactly[kShifts];
        if (left_out > 0) Distances<kShifts>(scan.scan, query_value.data(), query_sum, scored_exactly);
        for (size_t j = 0; j < shifts; ++j) {
          if ((scan.shifts >> j & 1) == 0) continue;
          const double approximate = left_out > 0 ? scored_exactly[j]
                                                  : 1.0 - 2.0 * static_cast<double>(scan.lanes[j]) / (query_sum[j] + scan_sum);
          if (!(approximate <= bound[j])) continue;
          candidates[j].emplace_back(approximate, scan.scan);
          std::vector<double>& heap = kept[j];
          if (heap.size() < k) {
            heap.push_back(approximate);
            std::push_heap(heap.begin(), heap.end());
          } else if (approximate < heap.front()) {
            std::pop_heap(heap.begin(), heap.end());
            heap.back() = approximate;
            std::push_heap(heap.begin(), heap.end());
          }
          if (heap.size() == k) {
            bound[j] = heap.front() + 2.0 * error[j];
            // The lanes' test at a reach no higher than 1 - bound: it lets through every scan within it.
            const double r_exact = 1.0 - bound[j];
            float r_float = static_cast<float>(r_exact);
            if (static_cast<double>(r_float) > r_exact) r_float = std::nextafter(r_float, -std::numeric_limits<float>::infinity());
            reach[j] = r_float;
          }
        }
      }
    }
  }
  // Per shift, the k-th least exact distance is within `error` of the k-th least approximate one,
  // so a scan whose approximate distance exceeds the latter by more than twice the error is farther
  // than the k-th nearest: the candidates left are scored exactly, and the k nearest are among them.
  exact.clear();
  size_t scored = 0;
  for (size_t j = 0; j < shifts; ++j) {
    std::vector<Neighbour>& out = nearest[j];
    out.clear();
    for (const auto& [approximate, s] : candidates[j]) {
      if (approximate > bound[j]) continue;
      if (stamp[s] != generation) {
        stamp[s] = generation;
        scored_at[s] = static_cast<uint32_t>(scored++);
        exact.resize(scored * shifts);
        Distances<kShifts>(s, query_value.data(), query_sum, exact.data() + (scored - 1) * shifts);
      }
      out.push_back(Neighbour{exact[static_cast<size_t>(scored_at[s]) * shifts + j], s});
    }
  }
  // Scans sharing no access point are at distance exactly 1: when the bound reaches it (fewer than
  // k scans share one, or nearly none shares much), the first of them by index may enter too.
  bool any_far = false;
  for (size_t j = 0; j < shifts; ++j) any_far |= bound[j] >= 1.0;
  if (any_far) {
    static const QueryScratch<std::vector<uint32_t>> met_sorted_slot;
    std::vector<uint32_t>& met_sorted = met_sorted_slot.Get();
    met_sorted.assign(met.begin(), met.begin() + static_cast<ptrdiff_t>(met_count));
    std::sort(met_sorted.begin(), met_sorted.end());
    static const QueryScratch<std::vector<uint32_t>> far_slot;
    std::vector<uint32_t>& far = far_slot.Get();
    far.clear();
    size_t next_met = 0;
    for (uint32_t s = 0; s < n && far.size() < k; ++s) {
      while (next_met < met_sorted.size() && met_sorted[next_met] < s) ++next_met;
      if (next_met < met_sorted.size() && met_sorted[next_met] == s) continue;
      far.push_back(s);
    }
    for (size_t j = 0; j < shifts; ++j) {
      if (bound[j] < 1.0) continue;
      for (uint32_t s : far) nearest[j].push_back(Neighbour{1.0, s});
    }
  }
  for (size_t j = 0; j < shifts; ++j) {
    std::vector<Neighbour>& out = nearest[j];
    const auto kth = out.begin() + static_cast<ptrdiff_t>(std::min(k, out.size()));
    std::partial_sort(out.begin(), kth, out.end());
    out.erase(kth, out.end());
  }
  for (const KnownReading& r : known) std::fill_n(query_value.data() + static_cast<size_t>(r.ap) * shifts, shifts, 0.0);
}

size_t KnnLocalizer::Impl::Nearest(const std::vector<KnownReading>& known, std::span<const double> shifts,
                                   std::vector<Neighbour>* nearest) const {
  // NearestAt for 1 to kMaxShifts shifts.
  static constexpr auto kByCount = []<size_t... kCounts>(std::index_sequence<kCounts...>) {
    return std::array{&Impl::NearestAt<kCounts + 1>...};
  }(std::make_index_sequence<kMaxShifts>());
  (this->*kByCount[shifts.size() - 1])(known, shifts.data(), nearest);
  size_t best = 0;
  double best_mean = MeanDistance(nearest[0]);
  for (size_t j = 1; j < shifts.size(); ++j) {
    const double mean = MeanDistance(nearest[j]);
    if (mean < best_mean) {
      best = j;
      best_mean = mean;
    }
  }
  return best;
}

KnnAnswer KnnLocalizer::Impl::Answer(const std::vector<Neighbour>& nearest, int32_t unknown) const {
  static const QueryScratch<std::vector<double>> weights_slot;
  std::vector<double>& weights = weights_slot.Get();
  weights.resize(nearest.size());
  for (size_t i = 0; i < nearest.size(); ++i) weights[i] = NeighbourWeight(nearest[i].distance);
  KnnAnswer answer;
  answer.unknown_bssids = unknown;
  answer.mean_distance = MeanDistance(nearest);
  int32_t building = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(true, locations[s].building);
  });
  int32_t floor = WeightedVote(nearest, weights, [&](uint32_t s) {
    return std::make_pair(locations[s].building == building, locations[s].floor);
  });
  double wx = 0.0, wy = 0.0, wsum = 0.0, building_weight = 0.0;
  for (size_t i = 0; i < nearest.size(); ++i) {
    const Location& loc = locations[nearest[i].scan];
    if (loc.building != building) continue;
    building_weight += weights[i];
    auto vote = std::find_if(answer.floor_votes.begin(), answer.floor_votes.end(),
                             [&](const auto& v) { return v.first == loc.floor; });
    if (vote == answer.floor_votes.end()) {
      answer.floor_votes.emplace_back(loc.floor, weights[i]);
    } else {
      vote->second += weights[i];
    }
    if (loc.floor != floor) continue;
    wx += weights[i] * loc.x;
    wy += weights[i] * loc.y;
    wsum += weights[i];
  }
  for (auto& vote : answer.floor_votes) vote.second /= building_weight;
  answer.location = Location{building, floor, wx / wsum, wy / wsum};
  return answer;
}

StatusOr<std::vector<KnnNeighbour>> KnnLocalizer::Neighbours(const std::vector<Reading>& readings) const {
  QueryScratchLease lease;
  static const QueryScratch<std::vector<KnownReading>> known_slot;
  std::vector<KnownReading>& known = known_slot.Get();
  std::vector<Neighbour> nearest;
  int32_t unknown = 0;
  FABLOC_RETURN_IF_ERROR(impl_->Known(readings, &known, &unknown));
  constexpr double kUnshifted[] = {0.0};
  impl_->Nearest(known, kUnshifted, &nearest);
  std::vector<KnnNeighbour> out(nearest.size());
  for (size_t i = 0; i < nearest.size(); ++i) {
    out[i] = KnnNeighbour{nearest[i].scan, nearest[i].distance, NeighbourWeight(nearest[i].distance)};
  }
  return out;
}

size_t KnnLocalizer::MemoryBytes() const {
  const Impl& m = *impl_;
  return sizeof(Impl) + m.vocabulary.MemoryBytes() + m.ap_block_offsets.capacity() * sizeof(uint32_t) +
         m.ap_blocks.capacity() * sizeof(Impl::BlockPostings) + m.posting_scans.capacity() * sizeof(uint32_t) +
         m.posting_values.capacity() * sizeof(float) + m.scan_spans.capacity() * sizeof(Impl::ScanSpan) +
         m.scan_readings.capacity() * sizeof(Impl::ScanReading) + m.scan_sums.capacity() * sizeof(float) +
         m.locations.capacity() * sizeof(Location);
}

StatusOr<KnnAnswer> KnnLocalizer::Localize(const std::vector<Reading>& readings) const {
  constexpr double kUnshifted[] = {0.0};
  return LocalizeAtBestShift(readings, kUnshifted);
}

StatusOr<KnnAnswer> KnnLocalizer::LocalizeAtBestShift(const std::vector<Reading>& readings,
                                                      std::span<const double> shifts_db) const {
  if (shifts_db.empty() || shifts_db.size() > kMaxShifts) {
    return Status::InvalidArgument("kNN: between 1 and " + std::to_string(kMaxShifts) + " RSSI shifts, got " +
                                   std::to_string(shifts_db.size()));
  }
  QueryScratchLease lease;
  static const QueryScratch<std::vector<KnownReading>> known_slot;
  std::vector<KnownReading>& known = known_slot.Get();
  int32_t unknown = 0;
  FABLOC_RETURN_IF_ERROR(impl_->Known(readings, &known, &unknown));
  // The shifts under which every reading stays finite (a shifted copy with a non-finite reading
  // is refused by Localize).
  double tried[kMaxShifts];
  size_t tries = 0;
  for (double shift : shifts_db) {
    const bool finite = std::all_of(readings.begin(), readings.end(),
                                    [&](const Reading& r) { return std::isfinite(r.rssi_dbm + shift); });
    if (finite) tried[tries++] = shift;
  }
  if (tries == 0) return Status::InvalidArgument("scan: every RSSI shift tried makes a reading non-finite");
  static const QueryScratch<std::array<std::vector<Neighbour>, kMaxShifts>> nearest_slot;
  std::array<std::vector<Neighbour>, kMaxShifts>& nearest = nearest_slot.Get();
  const size_t best = impl_->Nearest(known, std::span<const double>(tried, tries), nearest.data());
  return impl_->Answer(nearest[best], unknown);
}

}  // namespace fabloc
