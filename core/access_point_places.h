// For each access point, the places its postings hold, as words of a bitmap over the places (64
// places a word), and grouped by the level they hear it at. The union of a query's access points'
// words is the set of places the query touches, found at a cost per word rather than per posting,
// so the fast engine can start and finish only those places' sums (fast_engine.cc) instead of every
// place's; the runs by level let it add each posting with one value per run.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/place_database.h"

namespace fabloc {

class AccessPointPlaces {
 public:
  AccessPointPlaces() = default;
  explicit AccessPointPlaces(const PlaceDatabase& places);

  // The words of access point `ap`: [begin(ap), end(ap)) of word_index (place / 64, increasing)
  // and word_bits (bit place % 64 set for each place of that word among the ap's postings).
  uint32_t begin(uint32_t ap) const { return offsets_[ap]; }
  uint32_t end(uint32_t ap) const { return offsets_[ap + 1]; }
  const uint32_t* word_index() const { return word_index_.data(); }
  const uint64_t* word_bits() const { return word_bits_.data(); }

  // The same postings of `ap`'s places grouped by the place's level: the runs
  // [runs_begin(ap), runs_end(ap)) of runs(), each one level and the range [begin, end) of
  // run_places() that holds that level's places in increasing order. Within one access point a
  // place appears once, so adding its postings run by run gives each place the same sum as posting
  // order does, and a run adds one value to all its places: the engine's posting adds load a place
  // and its sums, nothing else (fast_engine.cc).
  struct LevelRun {
    uint32_t begin = 0;
    uint32_t end = 0;
    uint32_t level = 0;
  };
  uint32_t runs_begin(uint32_t ap) const { return run_offsets_[ap]; }
  uint32_t runs_end(uint32_t ap) const { return run_offsets_[ap + 1]; }
  const LevelRun* runs() const { return runs_.data(); }
  const uint32_t* run_places() const { return run_places_.data(); }

  size_t MemoryBytes() const;

 private:
  std::vector<uint32_t> offsets_{0};
  std::vector<uint32_t> word_index_;
  std::vector<uint64_t> word_bits_;
  std::vector<uint32_t> run_offsets_{0};
  std::vector<LevelRun> runs_;
  std::vector<uint32_t> run_places_;
};

}  // namespace fabloc
