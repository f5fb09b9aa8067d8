// The tracking filter's step, its estimate and the tracked localize; see track_filter.h.
#include "core/track_filter.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "core/query_scratch.h"
#include "core/site_model_impl.h"
#include "core/track_headings.h"

namespace fabloc {
namespace {

// The evidence a step considers: its heaviest places. The prediction can lift a place by at most
// log(1 / mix) nats, so places far below these do not matter.
constexpr size_t kEvidencePlaces = 64;

bool Positive(double v) { return std::isfinite(v) && v > 0.0; }

// The share of the anchor kept at each scan (TrackState::anchor): 0.8 averages about the last five
// answers. Chosen on WiFine's validation walks (0.75 and 0.85 do alike, 0.6 and 0.92 worse).
constexpr double kAnchorKept = 0.8;

// The power the carried posterior's weights are raised to before they predict the next scan: a
// fading memory. Consecutive scans of one spot are not independent evidence (UJIIndoorLoc's users
// scanned each reference point about ten times within seconds, and a scan's error drifts slowly
// along a walk); multiplied in at full weight, scan after scan, the same evidence counts again and
// again until the posterior collapses onto a few places. At 0.5 a repeated scan counts at most
// twice (1 / (1 - 0.5)). Chosen on held-out training folds: on UJIIndoorLoc's users seed 11 split,
// the one whose fit uses the place filter, the worst fold's ratio of tracked to single-scan mean
// error was 0.949 / 0.948 / 0.940 / 0.946 for powers 1 / 0.75 / 0.5 / 0.25.
constexpr double kCarriedPower = 0.5;

// How much the transition lets a phone at `from` be at `to` after the spread `sigma`: a Gaussian of
// the distance, times the floor and building penalties. At most 1.
double Reach(const Location& from, const Location& to, double inverse_two_sigma2, const TrackParams& params) {
  const double dx = from.x - to.x, dy = from.y - to.y;
  double log_reach = -(dx * dx + dy * dy) * inverse_two_sigma2;
  if (from.building != to.building) log_reach -= params.building_penalty;
  log_reach -= params.floor_penalty * std::abs(static_cast<double>(from.floor) - static_cast<double>(to.floor));
  return std::exp(log_reach);
}

// The track's heading, where its smoother moves: the places surveyed walking the other way weigh
// less (track_headings.h).
struct Heading {
  const std::vector<float>* place_headings = nullptr;  // null: no heading, no penalty
  double x = 0.0, y = 0.0, weight = 0.0;
  // Nats off `place`'s evidence.
  double Penalty(uint32_t place) const {
    if (place_headings == nullptr || !HasHeading((*place_headings)[place])) return 0.0;
    const double h = (*place_headings)[place];
    return weight * (1.0 - (x * std::cos(h) + y * std::sin(h)));
  }
};

bool SameFloor(const Location& a, const Location& b) { return a.building == b.building && a.floor == b.floor; }

// The track's heading at a scan whose own answer is `single`: the axis of the survey headings of
// the scan's evidence places on its floor (a mean of doubled angles, weighted by the evidence, so
// that a corridor walked both ways has one axis), pointed from the track's anchor towards the
// answer, its weight the heading weight times how well the places agree on the axis (the length of
// that mean, 0 to 1: a junction or a hall has no axis).
Heading TrackHeading(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                     const TrackState& previous, const TrackParams& params, const std::vector<float>* place_headings,
                     const Location& single) {
  Heading heading;
  if (!params.enabled || !(params.heading_weight > 0.0) || place_headings == nullptr ||
      place_headings->size() != locations.size() || !previous.has_anchor || evidence.empty() ||
      !SameFloor(previous.anchor, single)) {
    return heading;
  }
  const double best = evidence.front().log_weight;
  double c2 = 0.0, s2 = 0.0, total = 0.0;
  for (const PlaceEvidence& e : evidence) {
    const float h = (*place_headings)[e.place];
    if (!HasHeading(h) || !SameFloor(locations[e.place], single)) continue;
    const double w = std::exp(e.log_weight - best);
    c2 += w * std::cos(2.0 * h);
    s2 += w * std::sin(2.0 * h);
    total += w;
  }
  if (!(total > 0.0)) return heading;
  const double axis = 0.5 * std::atan2(s2, c2);
  double x = std::cos(axis), y = std::sin(axis);
  const double along = (single.x - previous.anchor.x) * x + (single.y - previous.anchor.y) * y;
  if (!(std::abs(along) > 0.0)) return heading;  // no displacement along the axis: no way to point it
  if (along < 0.0) x = -x, y = -y;
  heading.place_headings = place_headings;
  heading.x = x;
  heading.y = y;
  heading.weight = params.heading_weight * std::hypot(c2, s2) / total;
  return heading;
}

// The anchor `next` carries after a scan whose own answer is `single` (TrackState::anchor).
void CarryAnchor(const TrackState& previous, const Location& single, bool restarted, const TrackParams& params,
                 TrackState* next) {
  next->has_anchor = false;
  if (!params.enabled || !(params.heading_weight > 0.0)) return;
  next->has_anchor = true;
  next->anchor = single;
  if (restarted || !previous.has_anchor || !SameFloor(previous.anchor, single)) return;
  next->anchor.x = kAnchorKept * previous.anchor.x + (1.0 - kAnchorKept) * single.x;
  next->anchor.y = kAnchorKept * previous.anchor.y + (1.0 - kAnchorKept) * single.y;
}

// Where the scan's own answer moves when its evidence is weighed by the track's heading: the shift
// of the mean of the evidence's places on the answer's floor (weights as the filter's, before the
// prediction). The single-scan answer is placed by more than these places (answer.h), so it is
// shifted, not replaced.
void ShiftByHeading(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                    const Heading& heading, const TrackParams& params, Location* at) {
  if (heading.place_headings == nullptr || evidence.empty()) return;
  const double best = evidence.front().log_weight;
  double x0 = 0.0, y0 = 0.0, w0 = 0.0, x1 = 0.0, y1 = 0.0, w1 = 0.0;
  for (const PlaceEvidence& e : evidence) {
    const Location& l = locations[e.place];
    if (l.building != at->building || l.floor != at->floor) continue;
    const double w = std::exp(params.evidence_scale * (e.log_weight - best));
    const double v = w * std::exp(-heading.Penalty(e.place));
    x0 += w * l.x, y0 += w * l.y, w0 += w;
    x1 += v * l.x, y1 += v * l.y, w1 += v;
  }
  if (!(w0 > 0.0) || !(w1 > 0.0)) return;
  at->x += x1 / w1 - x0 / w0;
  at->y += y1 / w1 - y0 / w0;
}

// The posterior over the evidence's places after one step, into `posterior`; true when the
// prediction supported too little of the evidence and the posterior is the evidence alone.
bool FilterStep(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                const TrackState& previous, double elapsed_s, const TrackParams& params, const Heading& heading,
                std::vector<TrackPlace>* posterior) {
  posterior->clear();
  if (evidence.empty()) return false;
  const double best = evidence.front().log_weight;
  double total = 0.0;
  for (const PlaceEvidence& e : evidence) {
    const double w = std::exp(params.evidence_scale * (e.log_weight - best) - heading.Penalty(e.place));
    posterior->push_back(TrackPlace{e.place, w});
    total += w;
  }
  for (TrackPlace& p : *posterior) p.weight /= total;
  if (previous.empty() || !params.enabled) return false;

  const double sigma = params.min_sigma_m + params.speed_mps * std::max(0.0, elapsed_s);
  const double inverse_two_sigma2 = 1.0 / (2.0 * sigma * sigma);
  static const QueryScratch<std::vector<double>> predicted_slot;
  std::vector<double>& predicted = predicted_slot.Get();
  predicted.assign(posterior->size(), 0.0);
  double support = 0.0;
  // The carried weights, faded (kCarriedPower) before they predict.
  static const QueryScratch<std::vector<double>> carried_slot;
  std::vector<double>& carried = carried_slot.Get();
  carried.clear();
  double carried_total = 0.0;
  for (const TrackPlace& from : previous.places) {
    carried.push_back(std::pow(from.weight, kCarriedPower));
    carried_total += carried.back();
  }
  for (double& c : carried) c /= carried_total;
  for (size_t j = 0; j < posterior->size(); ++j) {
    const Location& to = locations[(*posterior)[j].place];
    double reach = 0.0;
    for (size_t f = 0; f < previous.places.size(); ++f) {
      const TrackPlace& from = previous.places[f];
      reach += carried[f] * Reach(locations[from.place], to, inverse_two_sigma2, params);
    }
    predicted[j] = reach;
    support += (*posterior)[j].weight * reach;
  }
  if (support < params.reset_support) return true;  // the posterior stays the scan's own evidence
  total = 0.0;
  for (size_t j = 0; j < posterior->size(); ++j) {
    TrackPlace& p = (*posterior)[j];
    p.weight *= (1.0 - params.mix) * predicted[j] + params.mix;
    total += p.weight;
  }
  for (TrackPlace& p : *posterior) p.weight /= total;
  return false;
}

// A scan this sure of its own building and floor (its posterior mass) keeps them when tracked.
constexpr double kScanFloorTrusted = 0.5;

// The tracked posterior's answer: see AdvanceTrack. `result` holds the scan's own answer on entry.
void TrackedEstimate(const std::vector<Location>& locations, const std::vector<TrackPlace>& posterior,
                     int position_places, LocalizeResult* result, std::vector<TrackPlace>* averaged) {
  averaged->clear();
  if (posterior.empty()) return;
  // (building, floor) masses; a site has a handful of floors.
  std::vector<std::pair<std::pair<int32_t, int32_t>, double>> floors;
  for (const TrackPlace& p : posterior) {
    const Location& l = locations[p.place];
    auto it = std::find_if(floors.begin(), floors.end(),
                           [&](const auto& f) { return f.first == std::make_pair(l.building, l.floor); });
    if (it == floors.end()) {
      floors.push_back({{l.building, l.floor}, p.weight});
    } else {
      it->second += p.weight;
    }
  }
  std::sort(floors.begin(), floors.end());
  std::vector<std::pair<int32_t, double>> buildings;
  for (const auto& [key, mass] : floors) {
    if (buildings.empty() || buildings.back().first != key.first) {
      buildings.push_back({key.first, mass});
    } else {
      buildings.back().second += mass;
    }
  }
  auto heavier = [](const auto& a, const auto& b) { return a.second < b.second; };
  int32_t building = std::max_element(buildings.begin(), buildings.end(), heavier)->first;
  int32_t floor = 0;
  double floor_mass = -1.0;
  for (const auto& [key, mass] : floors) {
    if (key.first == building && mass > floor_mass) floor = key.second, floor_mass = mass;
  }
  // The track overrides the scan's own building and floor only where the scan is unsure of them:
  // walks that change floor (WiFine's elevator rides) otherwise keep the old floor a scan too long.
  if (result->confidence >= kScanFloorTrusted) {
    for (const auto& [key, mass] : floors) {
      if (key == std::make_pair(result->location.building, result->location.floor)) {
        building = key.first, floor = key.second, floor_mass = mass;
      }
    }
  }
  // The posterior comes heaviest first only where the prediction kept the evidence's order: sort
  // the floor's places by weight (ties to the smaller place, so every replica averages alike).
  std::vector<TrackPlace> on_floor;
  for (const TrackPlace& p : posterior) {
    const Location& l = locations[p.place];
    if (l.building == building && l.floor == floor) on_floor.push_back(p);
  }
  std::sort(on_floor.begin(), on_floor.end(), [](const TrackPlace& a, const TrackPlace& b) {
    return a.weight > b.weight || (a.weight == b.weight && a.place < b.place);
  });
  on_floor.resize(std::min(on_floor.size(), static_cast<size_t>(std::max(1, position_places))));
  double wx = 0.0, wy = 0.0, wsum = 0.0;
  for (const TrackPlace& p : on_floor) {
    wx += p.weight * locations[p.place].x;
    wy += p.weight * locations[p.place].y;
    wsum += p.weight;
  }
  result->location = Location{building, floor, wx / wsum, wy / wsum};
  result->confidence = floor_mass;
  double spread = 0.0;
  for (const TrackPlace& p : posterior) {
    const Location& l = locations[p.place];
    const double dx = l.x - result->location.x, dy = l.y - result->location.y;
    spread += p.weight * (dx * dx + dy * dy);
  }
  result->accuracy_m = std::sqrt(spread);
  *averaged = std::move(on_floor);
}

// The weighted RMS distance of the places an answer averaged from where it now stands: what the
// single-scan accuracy radius is looked up by (answer.h), here after the filter and the smoother
// moved the answer.
double AveragedSpread(const std::vector<Location>& locations, const std::vector<TrackPlace>& averaged,
                      const Location& at) {
  double sum = 0.0, weight = 0.0;
  for (const TrackPlace& p : averaged) {
    const double dx = locations[p.place].x - at.x, dy = locations[p.place].y - at.y;
    sum += p.weight * (dx * dx + dy * dy);
    weight += p.weight;
  }
  return weight > 0.0 ? std::sqrt(sum / weight) : 0.0;
}

// The heaviest places of `posterior`, renormalised.
TrackState CarriedState(const std::vector<TrackPlace>& posterior, int64_t timestamp_ms) {
  TrackState state;
  state.timestamp_ms = timestamp_ms;
  state.places = posterior;
  std::sort(state.places.begin(), state.places.end(), [](const TrackPlace& a, const TrackPlace& b) {
    return a.weight > b.weight || (a.weight == b.weight && a.place < b.place);
  });
  if (state.places.size() > kMaxTrackPlaces) state.places.resize(kMaxTrackPlaces);
  double total = 0.0;
  for (const TrackPlace& p : state.places) total += p.weight;
  if (!(total > 0.0)) {
    state.places.clear();
    return state;
  }
  for (TrackPlace& p : state.places) p.weight /= total;
  return state;
}

// Velocities beyond this are not walks; the smoother's estimate is clamped to it.
constexpr double kMaxWalkingSpeed = 3.0;
// The velocity's spread when a track (re)starts: standing still or walking, either way.
constexpr double kStartVelocitySigma = 1.0;

TrackMotion StartMotion(const Location& at, const TrackParams& params) {
  TrackMotion m;
  m.x = at.x;
  m.y = at.y;
  m.var_position = params.measurement_sigma_m * params.measurement_sigma_m;
  m.var_velocity = kStartVelocitySigma * kStartVelocitySigma;
  return m;
}

// The answer's own error the smoother weighs a scan with: measurement_sigma_m, or with
// noise_per_radius that many of the scan's own accuracy radii (its 68 % radius, answer.h), so that a
// scan the survey explains well pulls the track more than a doubtful one.
constexpr double kMinMeasurementSigma = 0.5;
double MeasurementSigma(const LocalizeResult& single, const TrackParams& params) {
  if (!(params.noise_per_radius > 0.0) || !(single.accuracy_m > 0.0)) return params.measurement_sigma_m;
  return std::max(kMinMeasurementSigma, params.noise_per_radius * single.accuracy_m);
}

// One constant-velocity Kalman step on both axes towards the answer `at`, `dt` seconds after
// `m`. False (and `m` untouched) when `at` lies outside the gate of the prediction.
bool SmoothTowards(const Location& at, double dt, double measurement_sigma_m, const TrackParams& params,
                   TrackMotion* m) {
  const double q = params.accel_sigma * params.accel_sigma;
  const double px = m->x + m->vx * dt, py = m->y + m->vy * dt;
  const double pp = m->var_position + 2.0 * dt * m->cov_position_velocity + dt * dt * m->var_velocity +
                    q * dt * dt * dt / 3.0;
  const double pv = m->cov_position_velocity + dt * m->var_velocity + q * dt * dt / 2.0;
  const double vv = m->var_velocity + q * dt;
  const double r = measurement_sigma_m * measurement_sigma_m;
  const double s = pp + r;
  const double ix = at.x - px, iy = at.y - py;
  if ((ix * ix + iy * iy) / s > params.gate * params.gate) return false;
  const double kp = pp / s, kv = pv / s;
  m->x = px + kp * ix;
  m->y = py + kp * iy;
  m->vx = m->vx + kv * ix;
  m->vy = m->vy + kv * iy;
  const double speed = std::hypot(m->vx, m->vy);
  if (speed > kMaxWalkingSpeed) {
    m->vx *= kMaxWalkingSpeed / speed;
    m->vy *= kMaxWalkingSpeed / speed;
  }
  m->var_position = (1.0 - kp) * pp;
  m->cov_position_velocity = (1.0 - kp) * pv;
  m->var_velocity = vv - kv * pv;
  return true;
}

// Moves a tracked answer `share` of the way to the scan's own answer `single` when both stand on the
// same building and floor; an answer the track moved to another floor keeps the track's position.
void BlendTowardsSingle(const Location& single, double share, Location* at) {
  if (share <= 0.0 || single.building != at->building || single.floor != at->floor) return;
  at->x += share * (single.x - at->x);
  at->y += share * (single.y - at->y);
}

// Moves a continuing track's answer network_share of the way onto the walked network.
void MatchToNetwork(const WalkedNetwork* network, const TrackParams& params, Location* at) {
  if (network == nullptr || !(params.network_share > 0.0)) return;
  Location on;
  if (!network->Nearest(*at, params.network_gate_m, &on)) return;
  at->x += params.network_share * (on.x - at->x);
  at->y += params.network_share * (on.y - at->y);
}

}  // namespace

Status TrackParams::Validate() const {
  if (!Positive(speed_mps)) return Status::InvalidArgument("track speed_mps must be positive");
  if (!Positive(min_sigma_m)) return Status::InvalidArgument("track min_sigma_m must be positive");
  if (!(floor_penalty >= 0.0) || !std::isfinite(floor_penalty)) {
    return Status::InvalidArgument("track floor_penalty must be finite and not negative");
  }
  if (!(building_penalty >= 0.0) || !std::isfinite(building_penalty)) {
    return Status::InvalidArgument("track building_penalty must be finite and not negative");
  }
  if (!Positive(evidence_scale)) return Status::InvalidArgument("track evidence_scale must be positive");
  if (!(mix > 0.0 && mix <= 1.0)) return Status::InvalidArgument("track mix must be in (0, 1]");
  if (!(reset_support >= 0.0 && reset_support < 1.0)) {
    return Status::InvalidArgument("track reset_support must be in [0, 1)");
  }
  if (!Positive(accel_sigma)) return Status::InvalidArgument("track accel_sigma must be positive");
  if (!Positive(measurement_sigma_m)) return Status::InvalidArgument("track measurement_sigma_m must be positive");
  if (!Positive(gate)) return Status::InvalidArgument("track gate must be positive");
  if (!(single_share >= 0.0 && single_share <= 1.0)) {
    return Status::InvalidArgument("track single_share must be in [0, 1]");
  }
  if (!(heading_weight >= 0.0) || !std::isfinite(heading_weight)) {
    return Status::InvalidArgument("track heading_weight must be finite and not negative");
  }
  if (!(noise_per_radius >= 0.0) || !std::isfinite(noise_per_radius)) {
    return Status::InvalidArgument("track noise_per_radius must be finite and not negative");
  }
  if (!(network_share >= 0.0 && network_share <= 1.0)) {
    return Status::InvalidArgument("track network_share must be in [0, 1]");
  }
  if (!Positive(network_gate_m) || network_gate_m > kMaxNetworkGateM) {
    return Status::InvalidArgument("track network_gate_m must be positive and at most " +
                                   std::to_string(static_cast<int>(kMaxNetworkGateM)) + " m");
  }
  if (!accuracy.Valid() || accuracy.top_scale_key != 0.0) {
    return Status::InvalidArgument("track accuracy radii must have ascending finite edges, one more radius, "
                                   "finite radii >= 0 and no scaled top bin");
  }
  return Status::Ok();
}

// AdvanceTrack for every answer but one whose floor the kNN floor vote chose.
static bool AdvanceFilteredTrack(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                                 const TrackState& previous, double elapsed_s, int64_t timestamp_ms,
                                 const TrackParams& params, int position_places, LocalizeResult* answer,
                                 TrackState* next, const AccuracyCalibration* calibration,
                                 const std::vector<float>* place_headings, double* tracked_spread_m,
                                 const WalkedNetwork* network) {
  static const QueryScratch<std::vector<TrackPlace>> posterior_slot, averaged_slot;
  std::vector<TrackPlace>& posterior = posterior_slot.Get();
  std::vector<TrackPlace>& averaged = averaged_slot.Get();
  averaged.clear();
  const LocalizeResult single = *answer;
  const Heading heading = TrackHeading(locations, evidence, previous, params, place_headings, single.location);
  bool restarted = FilterStep(locations, evidence, previous, elapsed_s, params, heading, &posterior);
  *next = CarriedState(posterior, timestamp_ms);
  const bool continues = params.enabled && !previous.empty();
  // mix = 1 leaves the places' weights to the scan alone (the smoother may still follow the answers).
  if (continues && !restarted && !posterior.empty() && params.mix < 1.0) {
    TrackedEstimate(locations, posterior, position_places, answer, &averaged);
  }
  // With the places' weights the scan's alone, the track's heading still moves the scan's answer.
  if (continues && !restarted && averaged.empty()) {
    ShiftByHeading(locations, evidence, heading, params, &answer->location);
  }
  // Looked up by the places the answer averaged, from where it ended: the tracked answer's radius
  // on the site's own calibrated scale. A restarted or fresh track keeps the single-scan radius.
  // The radii fitted on held-out tracked answers serve where the fit made them (TrackParams::accuracy).
  if (params.accuracy.calibrated()) calibration = &params.accuracy;
  const bool wants_spread = calibration != nullptr || tracked_spread_m != nullptr;
  auto calibrate = [&] {
    if (!wants_spread || averaged.empty()) return;
    const double spread = AveragedSpread(locations, averaged, answer->location);
    if (tracked_spread_m != nullptr) *tracked_spread_m = spread;
    if (calibration == nullptr) return;
    answer->accuracy_m = calibration->Radius(spread);
    if (calibration == &params.accuracy && params.accuracy_relative) answer->accuracy_m *= single.accuracy_m;
  };
  // An answer that is the scan's own (a fresh or restarted track, the filter off) is left as it is.
  if (!params.enabled || !params.smooth) {
    BlendTowardsSingle(single.location, params.single_share, &answer->location);
    if (continues && !restarted) MatchToNetwork(network, params, &answer->location);
    calibrate();
    CarryAnchor(previous, single.location, restarted, params, next);
    return restarted;
  }
  // The smoother follows the answer within a building; a restart, a new building or a scan outside
  // its gate starts it again at the answer, which is then the scan's own.
  TrackMotion motion = previous.motion;
  const bool smoothed = continues && !restarted && previous.has_motion &&
                        SmoothTowards(answer->location, std::max(0.0, elapsed_s), MeasurementSigma(single, params), params,
                                      &motion);
  if (continues && previous.has_motion && !smoothed && !restarted) {
    // Outside the gate: the scan is beyond where the walk could be. Restart from the scan alone.
    restarted = true;
    *answer = single;
    FilterStep(locations, evidence, TrackState(), 0.0, params, Heading(), &posterior);
    *next = CarriedState(posterior, timestamp_ms);
    averaged.clear();
  }
  if (smoothed && averaged.empty() && wants_spread) {
    // The places' weights were the scan's alone (mix = 1): the smoother moved the scan's answer.
    LocalizeResult scratch = *answer;
    TrackedEstimate(locations, posterior, position_places, &scratch, &averaged);
  }
  if (smoothed) {
    answer->location.x = motion.x;
    answer->location.y = motion.y;
    answer->accuracy_m = std::sqrt(2.0 * motion.var_position);
  } else {
    motion = StartMotion(answer->location, params);
  }
  next->has_motion = true;
  next->motion = motion;
  BlendTowardsSingle(single.location, params.single_share, &answer->location);
  if (continues && !restarted) MatchToNetwork(network, params, &answer->location);
  calibrate();
  CarryAnchor(previous, single.location, restarted, params, next);
  return restarted;
}

bool AdvanceTrack(const std::vector<Location>& locations, const std::vector<PlaceEvidence>& evidence,
                  const TrackState& previous, double elapsed_s, int64_t timestamp_ms, const TrackParams& params,
                  int position_places, LocalizeResult* answer, TrackState* next,
                  const AccuracyCalibration* calibration, const std::vector<float>* place_headings,
                  double* tracked_spread_m, const WalkedNetwork* network) {
  const LocalizeResult single = *answer;
  if (tracked_spread_m != nullptr) *tracked_spread_m = -1.0;
  const bool restarted = AdvanceFilteredTrack(locations, evidence, previous, elapsed_s, timestamp_ms, params,
                                              position_places, answer, next, calibration, place_headings,
                                              tracked_spread_m, network);
  if (single.floor_from_knn_vote) {
    if (tracked_spread_m != nullptr) *tracked_spread_m = -1.0;
    // The filter's posterior never saw the vote that chose this floor: the scan's answer stands,
    // and the track goes on from its evidence.
    answer->location = single.location;
    answer->confidence = single.confidence;
    answer->accuracy_m = single.accuracy_m;
  }
  return restarted;
}

StatusOr<TrackedAnswer> LocalizeTracked(const SiteModel& model, const std::vector<Reading>& readings,
                                        const LocalizeOptions& options, const TrackState& previous,
                                        double elapsed_s, int64_t timestamp_ms) {
  if (options.top_k < 0) return Status::InvalidArgument("top_k must not be negative");
  QueryScratchLease lease;
  const SiteModel::Impl& impl = model.impl();
  auto query = impl.encoder.Encode(readings);
  if (!query.ok()) return query.status();
  static const QueryScratch<std::vector<double>> log_likelihoods_slot;
  std::vector<double>& log_likelihoods = log_likelihoods_slot.Get();
  static const QueryScratch<FingerprintMatches> matches_slot;
  FingerprintMatches& matches = matches_slot.Get();
  static const QueryScratch<std::vector<PlaceEvidence>> evidence_slot;
  std::vector<PlaceEvidence>& evidence = evidence_slot.Get();
  // The tracked evidence is the posterior answer's whatever the answer mode asked for.
  const FingerprintMatches* evidence_matches =
      impl.FastEvidence(*query, AnswerMode::kPosterior, impl.answer, &log_likelihoods, &matches);
  const FingerprintMatches* used = options.answer == AnswerMode::kPosterior ? evidence_matches : nullptr;
  TrackedAnswer answer;
  answer.result = MakeFastAnswer(impl.places, log_likelihoods, used, options.answer, impl.answer, options.top_k);
  impl.ApplyRawKnn(readings, options.answer, impl.answer, &answer.result);
  answer.result.unknown_bssids = query->unknown_bssids;
  answer.result.known_readings = query->known_readings;
  CollectPlaceEvidence(impl.places, log_likelihoods, evidence_matches, impl.answer, kEvidencePlaces, &evidence);
  const AccuracyCalibration& calibration =
      options.answer == AnswerMode::kTop1 ? impl.answer.top1_accuracy : impl.answer.accuracy;
  answer.motion_reset = AdvanceTrack(impl.places.locations(), evidence, previous, elapsed_s, timestamp_ms, impl.track,
                                     impl.answer.position_places, &answer.result, &answer.state, &calibration,
                                     &impl.place_headings, nullptr, &impl.walked_network);
  return answer;
}

const TrackParams& TrackParamsOf(const SiteModel& model) { return model.impl().track; }

}  // namespace fabloc
