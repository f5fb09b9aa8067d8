// For each access point, the places its postings hold, as words of a bitmap over the places (64
// places a word). The union of a query's access points' words is the set of places the query
// touches, found at a cost per word rather than per posting, so the fast engine can start and finish
// only those places' sums (fast_engine.cc) instead of every place's.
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

  // The same postings of `ap`'s places, each its place and level in one word (place << 8 | level):
  // [packed_begin(ap), packed_end(ap)) of packed(), in posting order. One load per posting where
  // the engine's posting adds are bound by loads (fast_engine.cc). Null when the places do not fit
  // 24 bits.
  const uint32_t* packed() const { return packs_ ? packed_.data() : nullptr; }
  uint32_t packed_begin(uint32_t ap) const { return packed_offsets_[ap]; }
  uint32_t packed_end(uint32_t ap) const { return packed_offsets_[ap + 1]; }

  size_t MemoryBytes() const;

 private:
  std::vector<uint32_t> offsets_{0};
  std::vector<uint32_t> word_index_;
  std::vector<uint64_t> word_bits_;
  bool packs_ = false;
  std::vector<uint32_t> packed_offsets_{0};
  std::vector<uint32_t> packed_;
};

}  // namespace fabloc
