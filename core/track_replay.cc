// The fixed-interval smoother over a replayed track; see track_replay.h.
#include "core/track_replay.h"

#include <cmath>
#include <cstddef>

namespace fabloc {
namespace {

// The speed's variance a segment starts with, (m/s)^2: a walker's speed, unknown in direction.
constexpr double kInitialSpeedVariance = 1.0;

// A symmetric 2x2 covariance of (position, velocity) along one axis; both axes share it, as they
// share the model and every answer's noise.
struct Covariance {
  double pp = 0.0, pv = 0.0, vv = 0.0;
};

// One scan's forward pass: the prediction before its answer and the estimate after, per axis
// (position, velocity), and the time step from the scan before (0, and no prediction, at a
// piece's first).
struct ForwardStep {
  double dt = 0.0;
  double predicted_x[2] = {0.0, 0.0}, predicted_y[2] = {0.0, 0.0};
  Covariance predicted;
  double filtered_x[2] = {0.0, 0.0}, filtered_y[2] = {0.0, 0.0};
  Covariance filtered;
};

// Whether the scan can take part in a segment: its answer and time are known.
bool Smoothable(const ReplayedScan& scan) {
  return scan.timestamp_ms != 0 && std::isfinite(scan.location.x) && std::isfinite(scan.location.y);
}

// The answer's position noise, one sigma per axis.
double Noise(const ReplayedScan& scan, const ReplayParams& params) {
  const bool known = scan.accuracy_m > 0.0 && std::isfinite(scan.accuracy_m);
  return known ? params.noise_per_radius * scan.accuracy_m : params.noise_without_radius_m;
}

// Whether `scan` continues the segment of `before` (both smoothable).
bool Continues(const ReplayedScan& before, const ReplayedScan& scan) {
  return !scan.starts_track && scan.location.building == before.location.building &&
         scan.location.floor == before.location.floor && scan.timestamp_ms >= before.timestamp_ms;
}

// The backward pass over steps[begin, end) of one segment, written into scans[first + ...].
void SmoothBackward(const std::vector<ForwardStep>& steps, size_t begin, size_t end, size_t first,
                    std::vector<ReplayedScan>* scans) {
  if (end - begin < 2) return;  // a piece of one scan keeps its answer
  (*scans)[first + (end - 1 - begin)].location.x = steps[end - 1].filtered_x[0];
  (*scans)[first + (end - 1 - begin)].location.y = steps[end - 1].filtered_y[0];
  double next_x[2] = {steps[end - 1].filtered_x[0], steps[end - 1].filtered_x[1]};
  double next_y[2] = {steps[end - 1].filtered_y[0], steps[end - 1].filtered_y[1]};
  Covariance next = steps[end - 1].filtered;
  for (size_t k = end - 1; k-- > begin;) {
    const ForwardStep& now = steps[k];
    const ForwardStep& after = steps[k + 1];
    // C = P_filtered(k) F(k+1)^T P_predicted(k+1)^-1, with F = [[1, dt], [0, 1]].
    const double dt = after.dt;
    const Covariance& f = now.filtered;
    const double a = f.pp + dt * f.pv, b = f.pv;  // P F^T = [[a, b], [c, d]]
    const double c = f.pv + dt * f.vv, d = f.vv;
    const Covariance& p = after.predicted;
    const double det = p.pp * p.vv - p.pv * p.pv;
    if (!(det > 0.0)) return;  // not met with positive noise; the earlier scans would keep their answers
    const double inv_pp = p.vv / det, inv_pv = -p.pv / det, inv_vv = p.pp / det;
    const double c00 = a * inv_pp + b * inv_pv, c01 = a * inv_pv + b * inv_vv;
    const double c10 = c * inv_pp + d * inv_pv, c11 = c * inv_pv + d * inv_vv;
    double x[2], y[2];
    const double dx0 = next_x[0] - after.predicted_x[0], dx1 = next_x[1] - after.predicted_x[1];
    const double dy0 = next_y[0] - after.predicted_y[0], dy1 = next_y[1] - after.predicted_y[1];
    x[0] = now.filtered_x[0] + c00 * dx0 + c01 * dx1;
    x[1] = now.filtered_x[1] + c10 * dx0 + c11 * dx1;
    y[0] = now.filtered_y[0] + c00 * dy0 + c01 * dy1;
    y[1] = now.filtered_y[1] + c10 * dy0 + c11 * dy1;
    // P_smoothed(k) = P_filtered(k) + C (P_smoothed(k+1) - P_predicted(k+1)) C^T.
    const double e_pp = next.pp - p.pp, e_pv = next.pv - p.pv, e_vv = next.vv - p.vv;
    const double m00 = c00 * e_pp + c01 * e_pv, m01 = c00 * e_pv + c01 * e_vv;
    const double m10 = c10 * e_pp + c11 * e_pv, m11 = c10 * e_pv + c11 * e_vv;
    Covariance smoothed;
    smoothed.pp = f.pp + m00 * c00 + m01 * c01;
    smoothed.pv = f.pv + m00 * c10 + m01 * c11;
    smoothed.vv = f.vv + m10 * c10 + m11 * c11;
    (*scans)[first + (k - begin)].location.x = x[0];
    (*scans)[first + (k - begin)].location.y = y[0];
    next_x[0] = x[0], next_x[1] = x[1], next_y[0] = y[0], next_y[1] = y[1];
    next = smoothed;
  }
}

// One segment, scans[first, last): the forward pass, cut where the gate rejects an answer, then
// the backward pass over each piece.
void SmoothSegment(size_t first, size_t last, const ReplayParams& params, std::vector<ReplayedScan>* scans) {
  std::vector<ForwardStep> steps(last - first);
  const double q2 = params.accel_sigma * params.accel_sigma;
  size_t piece = 0;
  for (size_t k = 0; k < steps.size(); ++k) {
    const ReplayedScan& scan = (*scans)[first + k];
    const double noise = Noise(scan, params);
    const double r = noise * noise;
    ForwardStep& step = steps[k];
    if (k > piece) {
      const ForwardStep& before = steps[k - 1];
      const double dt = static_cast<double>(scan.timestamp_ms - (*scans)[first + k - 1].timestamp_ms) / 1000.0;
      step.dt = dt;
      step.predicted_x[0] = before.filtered_x[0] + dt * before.filtered_x[1];
      step.predicted_x[1] = before.filtered_x[1];
      step.predicted_y[0] = before.filtered_y[0] + dt * before.filtered_y[1];
      step.predicted_y[1] = before.filtered_y[1];
      const Covariance& f = before.filtered;
      Covariance& p = step.predicted;
      p.pp = f.pp + 2.0 * dt * f.pv + dt * dt * f.vv + q2 * dt * dt * dt / 3.0;
      p.pv = f.pv + dt * f.vv + q2 * dt * dt / 2.0;
      p.vv = f.vv + q2 * dt;
      const double ix = scan.location.x - step.predicted_x[0], iy = scan.location.y - step.predicted_y[0];
      const double innovation_variance = p.pp + r;
      if (ix * ix + iy * iy <= params.gate * params.gate * innovation_variance) {
        const double gain_position = p.pp / innovation_variance, gain_velocity = p.pv / innovation_variance;
        step.filtered_x[0] = step.predicted_x[0] + gain_position * ix;
        step.filtered_x[1] = step.predicted_x[1] + gain_velocity * ix;
        step.filtered_y[0] = step.predicted_y[0] + gain_position * iy;
        step.filtered_y[1] = step.predicted_y[1] + gain_velocity * iy;
        step.filtered.pp = p.pp - gain_position * p.pp;
        step.filtered.pv = p.pv - gain_position * p.pv;
        step.filtered.vv = p.vv - gain_velocity * p.pv;
        continue;
      }
      SmoothBackward(steps, piece, k, first + piece, scans);
      piece = k;
    }
    // A piece's first scan: its answer, at an unknown speed (the backward pass never reads its
    // prediction).
    step = ForwardStep();
    step.filtered_x[0] = scan.location.x;
    step.filtered_y[0] = scan.location.y;
    step.filtered.pp = r;
    step.filtered.vv = kInitialSpeedVariance;
  }
  SmoothBackward(steps, piece, steps.size(), first + piece, scans);
}

}  // namespace

void ReplayTrack(std::vector<ReplayedScan>* scans, const ReplayParams& params) {
  size_t first = 0;
  while (first < scans->size()) {
    if (!Smoothable((*scans)[first])) {
      ++first;
      continue;
    }
    size_t last = first + 1;
    while (last < scans->size() && Smoothable((*scans)[last]) && Continues((*scans)[last - 1], (*scans)[last])) {
      ++last;
    }
    SmoothSegment(first, last, params, scans);
    first = last;
  }
}

}  // namespace fabloc
