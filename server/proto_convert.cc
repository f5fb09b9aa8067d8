// Conversions between fabloc.v1 messages and core types.
#include "server/proto_convert.h"

#include <cmath>
#include <ctime>
#include <optional>
#include <utility>
#include <string_view>
#include <unordered_map>

#include "server/request_validation.h"

namespace fabloc::server {
namespace {

std::string Indexed(std::string_view path, std::string_view field, size_t i) {
  std::string out(path);
  if (!out.empty()) out += '.';
  out += field;
  out += '[';
  out += std::to_string(i);
  out += ']';
  return out;
}

Status CheckFinite(double value, const char* field) {
  if (std::isfinite(value)) return Status::Ok();
  return Status::InvalidArgument(std::string(field) + ": must be a finite number");
}

Status DuplicateError(std::string_view path, size_t first, size_t second, const std::string& bssid) {
  return Status::InvalidArgument(Indexed(path, "readings", second) + ".bssid: '" + bssid +
                                 "' repeats " + Indexed(path, "readings", first) +
                                 "; a scan lists each access point once");
}

}  // namespace

StatusOr<std::vector<Reading>> ReadingsFromProto(
    const google::protobuf::RepeatedPtrField<v1::Reading>& readings, std::string_view path,
    bool allow_empty) {
  const size_t n = static_cast<size_t>(readings.size());
  auto field = [&] { return path.empty() ? std::string("readings") : std::string(path) + ".readings"; };
  if (n == 0 && !allow_empty) {
    return Status::InvalidArgument(field() + ": empty; a scan needs at least one reading");
  }
  if (n > kMaxReadingsPerScan) {
    return Status::InvalidArgument(field() + ": " + std::to_string(n) +
                                   " readings; at most 4096 are allowed in one scan");
  }
  std::vector<Reading> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const v1::Reading& r = readings[static_cast<int>(i)];
    if (!r.has_rssi_dbm()) {
      return Status::InvalidArgument(Indexed(path, "readings", i) +
                                     ".rssi_dbm: missing; every reading needs its RSSI in dBm");
    }
    // The reading's path is spelled out only for the message of an invalid one.
    if (!ValidateReading(r.bssid(), r.rssi_dbm(), "").ok()) {
      return ValidateReading(r.bssid(), r.rssi_dbm(), Indexed(path, "readings", i));
    }
    out.push_back(Reading{r.bssid(), r.rssi_dbm()});
  }
  if (std::optional<std::pair<size_t, size_t>> twice = RepeatedBssid(out)) {
    return DuplicateError(path, twice->first, twice->second, out[twice->second].bssid);
  }
  return out;
}

std::optional<std::pair<size_t, size_t>> RepeatedBssid(const std::vector<Reading>& readings) {
  const size_t n = readings.size();
  if (n <= 32) {
    for (size_t i = 1; i < n; ++i) {
      for (size_t j = 0; j < i; ++j) {
        if (readings[i].bssid == readings[j].bssid) return std::pair{j, i};
      }
    }
    return std::nullopt;
  }
  std::unordered_map<std::string_view, size_t> seen;
  seen.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    auto [it, inserted] = seen.emplace(readings[i].bssid, i);
    if (!inserted) return std::pair{it->second, i};
  }
  return std::nullopt;
}

Status AppendScansFromProto(const google::protobuf::RepeatedPtrField<v1::LabelledScan>& scans,
                            size_t first_index, std::vector<LabelledScan>* out) {
  out->reserve(out->size() + scans.size());
  for (int i = 0; i < scans.size(); ++i) {
    const v1::LabelledScan& p = scans[i];
    std::string path = Indexed("", "scans", first_index + static_cast<size_t>(i));
    StatusOr<std::vector<Reading>> readings = ReadingsFromProto(p.readings(), path, true);
    if (!readings.ok()) return readings.status();
    const v1::Location& loc = p.location();
    if (!std::isfinite(loc.x()) || !std::isfinite(loc.y())) {
      return Status::InvalidArgument(path + ".location: x and y must be finite numbers");
    }
    LabelledScan scan;
    scan.readings = std::move(*readings);
    scan.location = Location{loc.building(), loc.floor(), loc.x(), loc.y()};
    scan.user_id = p.user_id();
    scan.phone_id = p.phone_id();
    scan.timestamp = p.timestamp();
    out->push_back(std::move(scan));
  }
  return Status::Ok();
}

StatusOr<TrainOptions> TrainOptionsFromProto(const v1::TrainOptions& p) {
  TrainOptions o;
  FABLOC_RETURN_IF_ERROR(CheckFinite(p.bin_width_dbm(), "options.bin_width_dbm"));
  FABLOC_RETURN_IF_ERROR(CheckFinite(p.bin_lower_dbm(), "options.bin_lower_dbm"));
  FABLOC_RETURN_IF_ERROR(CheckFinite(p.pzge(), "options.pzge"));
  FABLOC_RETURN_IF_ERROR(CheckFinite(p.pzgne(), "options.pzgne"));
  if (p.bin_width_dbm() < 0) {
    return Status::InvalidArgument("options.bin_width_dbm: must be positive (0 means 5 dBm)");
  }
  if (p.bin_width_dbm() != 0) o.bins.width_dbm = p.bin_width_dbm();
  if (p.bin_lower_dbm() != 0) o.bins.lower_dbm = p.bin_lower_dbm();
  if (p.bin_count() < 0) {
    return Status::InvalidArgument("options.bin_count: must not be negative (0 means derived)");
  }
  o.bins.count = p.bin_count();
  if (Status s = o.bins.Validate(); !s.ok()) return s.WithContext("options");
  if (p.places_per_cluster() < 0) {
    return Status::InvalidArgument("options.places_per_cluster: must not be negative (0 means 10)");
  }
  if (p.places_per_cluster() > 0) o.split.places_per_cluster = p.places_per_cluster();
  o.split.seed = p.seed() == 0 ? 1 : p.seed();
  const bool has_pzge = p.pzge() != 0, has_pzgne = p.pzgne() != 0;
  if (has_pzge != has_pzgne) {
    return Status::InvalidArgument(std::string(has_pzge ? "options.pzgne" : "options.pzge") +
                                   ": must be set together with " +
                                   (has_pzge ? "options.pzge" : "options.pzgne") +
                                   " (or leave both 0 to tune them)");
  }
  if (has_pzge) {
    DetectorParams d{p.pzge(), p.pzgne()};
    if (Status s = d.Validate(); !s.ok()) return s.WithContext("options.pzge/options.pzgne");
    if (!p.tune()) o.detector = d;
  }
  o.tune = p.full_grid() ? TuneMode::kGrid : TuneMode::kFast;
  return o;
}

StatusOr<LocalizeOptions> LocalizeOptionsFromProto(const v1::LocalizeRequest& request) {
  return LocalizeOptionsOf(request.answer(), request.top_k());
}

StatusOr<LocalizeOptions> LocalizeOptionsOf(int answer, int32_t top_k) {
  LocalizeOptions o;
  switch (answer) {
    case v1::ANSWER_MODE_UNSPECIFIED:
    case v1::ANSWER_MODE_POSTERIOR: o.answer = AnswerMode::kPosterior; break;
    case v1::ANSWER_MODE_TOP1: o.answer = AnswerMode::kTop1; break;
    default:
      return Status::InvalidArgument("answer: unknown value " + std::to_string(answer));
  }
  if (top_k < 0 || top_k > kMaxTopK) {
    return Status::InvalidArgument("top_k: " + std::to_string(top_k) + " is outside [0, 1000]");
  }
  o.top_k = top_k;
  return o;
}

void LocationToProto(const Location& l, v1::Location* out) {
  out->set_building(l.building);
  out->set_floor(l.floor);
  out->set_x(l.x);
  out->set_y(l.y);
}

void LocalizeResultToProto(const LocalizeResult& r, v1::LocalizeResponse* out) {
  LocationToProto(r.location, out->mutable_location());
  out->set_confidence(r.confidence);
  out->set_new_place_probability(r.new_place_probability);
  out->set_accuracy_m(r.accuracy_m);
  out->set_unknown_bssids(r.unknown_bssids);
  out->set_known_readings(r.known_readings);
  out->mutable_matches()->Reserve(static_cast<int>(r.matches.size()));
  for (const PlaceMatch& m : r.matches) {
    v1::PlaceMatch* pm = out->add_matches();
    pm->set_place_id(m.place_id);
    pm->set_probability(m.probability);
    pm->set_log_likelihood(m.log_likelihood);
    LocationToProto(m.location, pm->mutable_location());
  }
}

void TrackStepToProto(const TrackStep& step, v1::LocalizeResponse* out) {
  LocalizeResultToProto(step.result, out);
  out->set_track_token(step.token);
  if (step.reset == TrackResetReason::kNone) return;
  v1::TrackReset* reset = out->mutable_track_reset();
  reset->set_message(step.reset_message);
  switch (step.reset) {
    case TrackResetReason::kNone: break;
    case TrackResetReason::kModelChanged: reset->set_reason(v1::TrackReset::MODEL_CHANGED); break;
    case TrackResetReason::kExpired: reset->set_reason(v1::TrackReset::EXPIRED); break;
    case TrackResetReason::kTimeWentBackwards: reset->set_reason(v1::TrackReset::TIME_WENT_BACKWARDS); break;
    case TrackResetReason::kGap: reset->set_reason(v1::TrackReset::GAP); break;
    case TrackResetReason::kUnexplainedMotion: reset->set_reason(v1::TrackReset::UNEXPLAINED_MOTION); break;
  }
}

void SiteToProto(const SiteSnapshot& site, v1::Site* out) {
  out->set_name(site.name);
  switch (site.state) {
    case SiteState::kServing: out->set_state(v1::Site::SERVING); break;
    case SiteState::kTraining: out->set_state(v1::Site::TRAINING); break;
    case SiteState::kFailed: out->set_state(v1::Site::FAILED); break;
  }
  out->set_retraining(site.retraining);
  out->set_error(site.error);
  if (site.served == nullptr) return;
  const ModelInfo& info = site.served->model->info();
  out->set_model_version(site.served->version);
  out->set_places(info.places);
  out->set_access_points(info.access_points);
  out->set_features(info.features);
  out->set_trained_at(FormatRfc3339(info.trained_at_unix_ms));
  out->set_pzge(info.detector.pzge);
  out->set_pzgne(info.detector.pzgne);
  out->set_bin_width_dbm(info.bins.width_dbm);
  out->set_memory_bytes(site.served->memory_bytes);
}

std::string FormatRfc3339(int64_t unix_ms) {
  std::time_t seconds = static_cast<std::time_t>(unix_ms / 1000);
  int millis = static_cast<int>(unix_ms % 1000);
  if (millis < 0) {
    millis += 1000;
    seconds -= 1;
  }
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char buf[40];
  size_t n = std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(buf + n, sizeof buf - n, ".%03dZ", millis);
  return buf;
}

}  // namespace fabloc::server
