// The places of each access point's postings as bitmap words; see access_point_places.h.
#include "core/access_point_places.h"

namespace fabloc {

AccessPointPlaces::AccessPointPlaces(const PlaceDatabase& places) {
  const uint32_t aps = places.num_aps();
  const uint32_t* entry = places.posting_entry();
  offsets_.assign(1, 0);
  offsets_.reserve(aps + 1);
  for (uint32_t ap = 0; ap < aps; ++ap) {
    const uint32_t end = places.posting_places_end(ap);
    for (uint32_t j = places.posting_begin(ap); j < end; ++j) {
      const uint32_t word = entry[j] / 64;
      const uint64_t bit = uint64_t{1} << (entry[j] % 64);
      // Postings are sorted by entry, so a word's places are consecutive.
      if (word_index_.size() > offsets_.back() && word_index_.back() == word) {
        word_bits_.back() |= bit;
      } else {
        word_index_.push_back(word);
        word_bits_.push_back(bit);
      }
    }
    offsets_.push_back(static_cast<uint32_t>(word_index_.size()));
  }
  packs_ = places.num_places() <= (uint32_t{1} << 24);
  if (!packs_) return;
  const uint8_t* level = places.posting_level();
  packed_offsets_.assign(1, 0);
  packed_offsets_.reserve(aps + 1);
  for (uint32_t ap = 0; ap < aps; ++ap) {
    const uint32_t end = places.posting_places_end(ap);
    for (uint32_t j = places.posting_begin(ap); j < end; ++j) packed_.push_back(entry[j] << 8 | level[j]);
    packed_offsets_.push_back(static_cast<uint32_t>(packed_.size()));
  }
}

size_t AccessPointPlaces::MemoryBytes() const {
  return offsets_.capacity() * sizeof(uint32_t) + word_index_.capacity() * sizeof(uint32_t) +
         word_bits_.capacity() * sizeof(uint64_t) + (packed_offsets_.capacity() + packed_.capacity()) * sizeof(uint32_t);
}

}  // namespace fabloc
