// The tracking filter: a posterior over a site's places carried from one scan of a walk to the next.
//
// Each step predicts where the phone can be now from where it was (a walking-speed transition whose
// spread grows with the elapsed time; floor and building changes allowed but penalised), then
// weighs that prediction with the scan's own per-place evidence (CollectPlaceEvidence, answer.h)
// raised to a fitted power, mixed with a uniform share so a scan can always pull the track away.
// Real sequences are not all walks (phones shared, clocks wrong): when the evidence falls where the
// prediction gives almost no support (a jump beyond walking speed), the filter restarts from the
// scan alone, and the answer of a fresh track is exactly the single-scan answer. The parameters are
// fitted per site (track_fitting.h); a site whose held-out walks do not gain is served with the
// filter off, which answers every scan as alone.
#pragma once

#include <cstdint>
#include <vector>

#include "core/accuracy_calibration.h"
#include "core/answer.h"
#include "core/scan.h"
#include "core/site_model.h"
#include "core/status.h"
#include "core/walked_network.h"

namespace fabloc {

struct TrackParams {
  bool enabled = true;
  double speed_mps = 1.5;          // the transition's spread grows by this much per elapsed second
  double min_sigma_m = 4.0;        // its spread at no elapsed time
  double floor_penalty = 3.0;      // nats per floor changed
  double building_penalty = 8.0;   // nats for a change of building
  double evidence_scale = 0.5;     // the power the scan's evidence is raised to
  double mix = 0.1;                // uniform share of the prediction: how far a scan alone can pull
                                   // (1: the places' weights are the scan's alone)
  double reset_support = 0.01;     // below this share of the evidence predicted, the track restarts
  // The position smoother on the answers (a constant-velocity Kalman filter per axis): the
  // walker's acceleration noise, the answers' own error, and the gate (in standard deviations of
  // the predicted answer) beyond which a scan restarts the track.
  bool smooth = false;
  double accel_sigma = 0.3;         // m/s^2
  double measurement_sigma_m = 6.0;
  double gate = 3.0;
  // With this above 0, the answers' own error is this many of each scan's single-scan accuracy
  // radius instead of measurement_sigma_m: a scan the survey explains well pulls the track more.
  double noise_per_radius = 0.0;
  // The share of the way the tracked position moves to the scan's own single-scan answer when both
  // are on the same floor (0: the filter's alone). The single-scan answer carries what the filter's
  // place average does not (the voters' kNN position share, answer.h); the blend is of the answers
  // only, so what the track carries to the next scan is the filter's and the smoother's.
  double single_share = 0.0;
  // Nats taken from a place's evidence per unit of (1 - cos) between the track's heading and the
  // heading the place was surveyed walking (track_headings.h): a fingerprint depends on which way
  // the walker faced. The track's heading is the axis of the survey headings of the scan's own
  // places (a corridor is walked one way or the other), pointed the way the scan's answer moved
  // from the track's anchor (TrackState), and weighs by how well those places agree on the axis.
  // 0: headings ignored, and no anchor is carried.
  double heading_weight = 0.0;
  // The share of the way a continuing track's answer moves onto the nearest point of the site's
  // walked network (walked_network.h) within network_gate_m on its floor, last of all: answers
  // between two corridors or inside a wall move onto a path people walked. 0: off. Like the
  // single-scan share it moves the answer only; the carried state is the filter's and the smoother's.
  double network_share = 0.0;
  double network_gate_m = 4.0;
  // The tracked answers' accuracy radii by the spread of the places they averaged (AdvanceTrack),
  // fitted on the tracked answers of the held-out folds the parameters were chosen on
  // (track_fitting.h): a tracked answer errs differently from a single scan of the same spread.
  // Not calibrated (files before it, a filter that is off): the site's single-scan spread radii.
  AccuracyCalibration accuracy;
  // The radii above are factors of the scan's own single-scan radius (which the site keys on how
  // well the survey explains the scan, answer.h) rather than metres; the fit chooses which.
  bool accuracy_relative = false;
  Status Validate() const;
};

// The smoother's state: position and velocity, and their covariance, the same for both axes.
struct TrackMotion {
  double x = 0.0, y = 0.0, vx = 0.0, vy = 0.0;
  double var_position = 0.0, cov_position_velocity = 0.0, var_velocity = 0.0;
};

// One carried place and its posterior weight (the weights of a state sum to 1).
struct TrackPlace {
  uint32_t place = 0;
  double weight = 0.0;
};

// What a track carries between scans: the heaviest places of its posterior (at most
// kMaxTrackPlaces) and when the last scan was taken (the phone's clock, 0 when unknown).
inline constexpr size_t kMaxTrackPlaces = 12;
struct TrackState {
  std::vector<TrackPlace> places;
  int64_t timestamp_ms = 0;
  bool has_motion = false;  // `motion` holds the smoother's state (it was on for the last scan)
  TrackMotion motion;
  // The anchor: a running mean of the scans' own single-scan answers since the track reached this
  // building and floor, which trails the walker by several scans. Which way the scan's answer lies
  // from it says which way the walk goes along its corridor: over that baseline, more surely than
  // the smoother's velocity (answers that trail the walker by a scan or two). Carried only when
  // the filter weighs headings.
  bool has_anchor = false;
  Location anchor;
  bool empty() const { return places.empty(); }
};

// One step of a track on a scan's evidence already collected (CollectPlaceEvidence, heaviest
// first): `previous` is the state after the last scan (empty: a fresh track), `elapsed_s` the time
// since it. `next` receives the state to carry. Returns true when the prediction did not support
// the evidence and the track restarted from this scan.
//
// `answer` holds the scan's single-scan answer on entry. When the filter is on and the track goes
// on, its location, confidence and accuracy_m become the tracked posterior's: the heaviest building
// and floor (unless the scan put at least half its own mass on its answer's, which then stay), the
// position averaged over that floor's `position_places` heaviest places, and with `smooth` the
// position is then the smoother's.
//
// accuracy_m: with a `calibration` (the site's accuracy radii, answer.h), a tracked answer's radius
// is looked up by the weighted RMS distance of the places it averaged from where the answer ended;
// without one it is the posterior's RMS spread (the smoother's, when it moved the answer). Where
// `params.accuracy` is calibrated it takes the place of `calibration` (its radius times the scan's
// own accuracy_m when accuracy_relative). `tracked_spread_m` (optional) receives that spread, or -1
// when the answer keeps the scan's own radius: a fresh or restarted track, the filter off, a floor
// the kNN vote chose, or the places' weights the scan's alone without the smoother.
//
// With `place_headings` (one per place, NaN for none) and a heading_weight, a track with an anchor
// on the scan's floor weighs each place's evidence by how well the place's heading agrees with the
// track's (TrackParams::heading_weight).
//
// With a `network` and a network_share, a continuing track's answer moves onto the walked network
// (TrackParams::network_share); a fresh or restarted track's answer stays the scan's own.
//
// A scan whose floor the raw-RSSI kNN floor vote chose (LocalizeResult::floor_from_knn_vote) keeps
// its own location, confidence and accuracy_m: the filter weighs FAB-MAP's evidence only.
bool AdvanceTrack(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                  const TrackState& previous, double elapsed_s, int64_t timestamp_ms, const TrackParams& params,
                  int position_places, LocalizeResult* answer, TrackState* next,
                  const AccuracyCalibration* calibration = nullptr,
                  const std::vector<float>* place_headings = nullptr, double* tracked_spread_m = nullptr,
                  const WalkedNetwork* network = nullptr);

struct TrackedAnswer {
  LocalizeResult result;
  TrackState state;
  bool motion_reset = false;  // the scan was beyond what the track could explain; it restarted
};

// Locates one scan of a track: the single-scan answer (matches, new-place probability, counts)
// with location, confidence and accuracy from the filtered posterior. A fresh or restarted track,
// or a site whose filter is off, answers the single-scan location. Errors as SiteModel::Localize.
StatusOr<TrackedAnswer> LocalizeTracked(const SiteModel& model, const std::vector<Reading>& readings,
                                        const LocalizeOptions& options, const TrackState& previous,
                                        double elapsed_s, int64_t timestamp_ms);

// The filter parameters a model was trained with (fitted, or the defaults).
const TrackParams& TrackParamsOf(const SiteModel& model);

}  // namespace fabloc
