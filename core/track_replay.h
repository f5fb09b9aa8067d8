// Replaying a recorded track: each scan's tracked answer revised with the scans that came after it.
//
// A live track answers each scan from the scans before it (track_filter.h): its answers trail the
// walker, and their errors drift slowly along the walk rather than jump from scan to scan. A backend
// that replays a whole log has the later scans too. This is a fixed-interval smoother over the
// tracked answers (Rauch-Tung-Striebel, a constant-velocity model per axis): a forward Kalman pass,
// each answer weighed by its own accuracy radius, then a backward pass that carries the later
// answers back, so that each scan gets what the whole walk says of it.
//
// Only positions move. A segment ends where the track started or restarted, where the answer
// changes building or floor, where a scan has no timestamp (it keeps its answer), and where an
// answer lies beyond the forward pass's gate (a jump the walk cannot explain): each segment is
// smoothed alone, so that no answer is averaged across a teleport, a lift ride or another phone's
// walk. Building, floor, confidence and accuracy radius stay the tracked answer's (the radii stay
// conservative).
#pragma once

#include <cstdint>
#include <vector>

#include "core/scan.h"

namespace fabloc {

struct ReplayedScan {
  Location location;       // in: the tracked answer; out: the replayed one
  double accuracy_m = 0.0;  // the answer's 68 % radius; 0 (or not a positive number): unknown
  int64_t timestamp_ms = 0;  // the phone's clock; 0: unknown (the scan keeps its answer)
  bool starts_track = false;  // the scan started or restarted its track
};

// The same for every site: chosen on held-out walks, users and phones of training data only
// (docs/tracking-history.md, "Replaying a recorded track").
struct ReplayParams {
  double accel_sigma = 0.1;       // the walker's acceleration noise, m/s^2
  double noise_per_radius = 2.0;  // an answer's position noise (one sigma per axis) in its accuracy radii
  // The noise of an answer without a radius (a site whose radii were not calibrated: a fixed
  // detector), as the live smoother's default answer error (track_filter.h).
  double noise_without_radius_m = 6.0;
  double gate = 3.0;  // an answer further than this many sigmas from the prediction starts a segment
};

// Revises the locations of `scans` (one track, in time order) in place.
void ReplayTrack(std::vector<ReplayedScan>* scans, const ReplayParams& params = ReplayParams());

}  // namespace fabloc
