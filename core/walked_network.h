// The walked network of a site: the paths its training walks took, for matching a tracked answer
// onto where people walk (track_filter.h, TrackParams::network_share).
//
// Consecutive scans of one training walk (track_sequences.h) on the same building and floor, at
// most kMaxNetworkStepSeconds apart and kMaxNetworkStepM long, are one step of the network; a run of
// steps is a polyline, simplified within kNetworkTolerance m so that a straight corridor stores its
// ends only. Walks give corridors, doors and stairs: a tracked answer between two corridors, or
// inside a wall, moves onto the nearest path walked. Training data that was not walked (scans
// without timestamps, or surveys standing at reference points) gives few or no steps, and the fit
// switches the matching off where it does not help the held-out walks.
#pragma once

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

inline constexpr int64_t kMaxNetworkStepSeconds = 15;
inline constexpr double kMaxNetworkStepM = 6.0;
inline constexpr double kNetworkTolerance = 0.25;
// The farthest a tracked answer may be moved onto the network (TrackParams::network_gate_m).
inline constexpr double kMaxNetworkGateM = 50.0;

// Immutable after construction; thread-safe to query.
class WalkedNetwork {
 public:
  WalkedNetwork() = default;

  // The network of `scans`' walks.
  static WalkedNetwork FromWalks(const std::vector<LabelledScan>& scans);
  // The stored form (model format 11): the polylines' points one after another, and the index of
  // each polyline's first point (ascending, each polyline at least two points, all on one building
  // and floor). INVALID_ARGUMENT naming what is wrong otherwise.
  static StatusOr<WalkedNetwork> FromPolylines(std::vector<Location> points, std::vector<uint32_t> starts);

  const std::vector<Location>& points() const { return points_; }
  const std::vector<uint32_t>& starts() const { return starts_; }
  bool empty() const { return points_.empty(); }
  size_t MemoryBytes() const;

  // The nearest point of the network on `at`'s building and floor within `gate_m` of it, into
  // `out`; false (and `out` untouched) when there is none.
  bool Nearest(const Location& at, double gate_m, Location* out) const;

 private:
  void BuildIndex();

  std::vector<Location> points_;
  std::vector<uint32_t> starts_;
  // Each step (the index of its first point) under every grid cell its bounding box touches.
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

}  // namespace fabloc
