// The places of each access point's postings as bitmap words and as runs by level; see access_point_places.h.
#include "core/access_point_places.h"

#include <vector>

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
  // Each access point's places by level (a counting sort, stable, so each run stays increasing).
  const uint8_t* level = places.posting_level();
  run_offsets_.assign(1, 0);
  run_offsets_.reserve(aps + 1);
  std::vector<uint32_t> count, next(256);
  for (uint32_t ap = 0; ap < aps; ++ap) {
    const uint32_t begin = places.posting_begin(ap), end = places.posting_places_end(ap);
    count.assign(256, 0);
    for (uint32_t j = begin; j < end; ++j) ++count[level[j]];
    const uint32_t first = static_cast<uint32_t>(run_places_.size());
    uint32_t at = first;
    for (uint32_t l = 0; l < 256; ++l) {
      if (count[l] == 0) continue;
      runs_.push_back(LevelRun{at, at + count[l], l});
      next[l] = at;
      at += count[l];
    }
    run_places_.resize(at);
    for (uint32_t j = begin; j < end; ++j) run_places_[next[level[j]]++] = entry[j];
    run_offsets_.push_back(static_cast<uint32_t>(runs_.size()));
  }
  // Appending left up to twice the words and runs in capacity, for the model's whole life.
  word_index_.shrink_to_fit();
  word_bits_.shrink_to_fit();
  runs_.shrink_to_fit();
}

size_t AccessPointPlaces::MemoryBytes() const {
  return offsets_.capacity() * sizeof(uint32_t) + word_index_.capacity() * sizeof(uint32_t) +
         word_bits_.capacity() * sizeof(uint64_t) + (run_offsets_.capacity() + run_places_.capacity()) * sizeof(uint32_t) +
         runs_.capacity() * sizeof(LevelRun);
}

}  // namespace fabloc
