// libFuzzer target: server/http_request_decoding.h, the unit the HTTP facade decodes requests with.
//
// Each input is decoded the ways the facade decodes a request: as the JSON body of
// POST /v1/sites/{site}:localize, as a JSON body of POST /v1/sites/{site}:train, and, split at its
// first newline, as a query string with a CSV training body. Contract: decoding never crashes; a
// refusal is INVALID_ARGUMENT with a message; a decoded localize request that the service's checks
// accept is answered by a real (tiny) model; accepted readings are finite, in range, present and
// unique per scan; what the decoder accepted prints (server/proto_json.h) to JSON that decodes
// back to the same message; and the lean localize reader (server/localize_scan_json.h) takes only
// what the general path accepts, read the same way.
#include <cmath>
#include <cstring>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <set>
#include <string>
#include <string_view>

#include "fabloc/v1/localizer.pb.h"
#include "server/http_request_decoding.h"
#include "server/localize_scan_json.h"
#include "server/proto_convert.h"
#include "server/proto_json.h"
#include "server/request_validation.h"
#include "server/training_input.h"
#include "tests/fuzz/tiny_site.h"

namespace {

constexpr char kSite[] = "campus";

void Check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "contract violated: %s\n", what);
    std::abort();
  }
}

void CheckRefusal(const fabloc::Status& s) {
  Check(s.code() == fabloc::StatusCode::kInvalidArgument, "a refused request is INVALID_ARGUMENT");
  Check(!s.message().empty(), "a refusal has a message");
}

// The JSON printed for `message` decodes back to an equal message.
void CheckRoundTrip(const google::protobuf::Message& message) {
  const std::string json = fabloc::server::ProtoToJson(message);
  std::unique_ptr<google::protobuf::Message> again(message.New());
  const fabloc::Status s = fabloc::server::ParseProtoJson(json, "printed JSON", again.get());
  if (!s.ok()) std::fprintf(stderr, "%s\n%s\n", json.c_str(), s.ToString().c_str());
  Check(s.ok(), "printed JSON decodes");
  // Byte for byte (the messages have no maps, so serializing is deterministic): doubles, NaN and
  // -0 included.
  Check(message.SerializeAsString() == again->SerializeAsString(),
        "printed JSON decodes to the same message");
}

void CheckReadings(const std::vector<fabloc::Reading>& readings) {
  std::set<std::string_view> seen;
  for (const fabloc::Reading& r : readings) {
    Check(!r.bssid.empty() && r.bssid.size() <= fabloc::server::kMaxBssidLength, "BSSID length");
    Check(std::isfinite(r.rssi_dbm), "finite RSSI");
    Check(r.rssi_dbm >= fabloc::server::kMinRssiDbm && r.rssi_dbm <= fabloc::server::kMaxRssiDbm,
          "RSSI in range");
    Check(seen.insert(r.bssid).second, "unique BSSIDs");
  }
  Check(readings.size() <= fabloc::server::kMaxReadingsPerScan, "readings per scan");
}

void CheckSiteName(const std::string& site) {
  Check(site.find('/') == std::string::npos && site.find('.') == std::string::npos,
        "an accepted site name cannot leave the model directory");
}

// The lean reader's scan is the general path's: the same readings (RSSI bit for bit), options,
// site, track token and timestamp.
void CheckSameScan(const fabloc::server::LocalizeScan& lean, const fabloc::v1::LocalizeRequest& request,
                   const std::vector<fabloc::Reading>& readings, const fabloc::LocalizeOptions& options) {
  Check(lean.site == request.site(), "lean reader: the site");
  Check(lean.readings.size() == readings.size(), "lean reader: the readings");
  for (size_t i = 0; i < readings.size(); ++i) {
    Check(lean.readings[i].bssid == readings[i].bssid, "lean reader: a BSSID");
    Check(std::memcmp(&lean.readings[i].rssi_dbm, &readings[i].rssi_dbm, sizeof(double)) == 0,
          "lean reader: an RSSI");
  }
  Check(lean.options.answer == options.answer && lean.options.top_k == options.top_k,
        "lean reader: the options");
  Check(lean.track_token == request.track_token() && lean.timestamp_ms == request.timestamp_ms(),
        "lean reader: the track token and timestamp");
}

void FuzzLocalize(std::string_view body) {
  static const std::shared_ptr<const fabloc::SiteModel> model = fabloc::fuzz::TrainTinySite();
  fabloc::server::LocalizeScan lean;
  const bool lean_took = fabloc::server::DecodeLocalizeScan(body, kSite, &lean);
  auto refused = [&](const fabloc::Status& s) {
    Check(!lean_took, "the lean reader refuses what the general path refuses");
    CheckRefusal(s);
  };
  fabloc::v1::LocalizeRequest request;
  if (fabloc::Status s = fabloc::server::DecodeLocalizeRequest(body, kSite, &request); !s.ok()) {
    return refused(s);
  }
  Check(request.site() == kSite, "the path's site is the request's");
  CheckRoundTrip(request);
  auto options = fabloc::server::LocalizeOptionsFromProto(request);
  if (!options.ok()) return refused(options.status());
  auto readings = fabloc::server::ReadingsFromProto(request.readings(), "", false);
  if (!readings.ok()) return refused(readings.status());
  if (lean_took) CheckSameScan(lean, request, *readings, *options);
  Check(!readings->empty(), "an accepted scan has readings");
  for (const fabloc::v1::Reading& r : request.readings()) Check(r.has_rssi_dbm(), "RSSI present");
  CheckReadings(*readings);
  auto result = model->Localize(*readings, *options);
  Check(result.ok(), "a checked request is answered");
  Check(result->matches.size() <= static_cast<size_t>(request.top_k()), "top_k respected");
  Check(std::isfinite(result->confidence) && std::isfinite(result->new_place_probability),
        "finite answer");
  for (const fabloc::PlaceMatch& m : result->matches) {
    Check(m.probability >= 0.0 && m.probability <= 1.0 + 1e-9, "probability in [0, 1]");
  }
  fabloc::v1::LocalizeResponse response;
  fabloc::server::LocalizeResultToProto(*result, &response);
  CheckRoundTrip(response);
}

void CheckTrainingInput(fabloc::server::TrainingInput& input) {
  CheckSiteName(input.site());
  Check(input.site() == kSite, "the path's site is the training's");
  CheckRoundTrip(input.options());
  auto options = fabloc::server::TrainOptionsFromProto(input.options());
  if (!options.ok()) return CheckRefusal(options.status());
  Check(options->bins.Validate().ok(), "accepted bins are valid");
  if (options->detector) Check(options->detector->Validate().ok(), "accepted detector is valid");
  for (const fabloc::LabelledScan& scan : input.scans()) {
    CheckReadings(scan.readings);
    Check(std::isfinite(scan.location.x) && std::isfinite(scan.location.y), "finite location");
  }
}

void FuzzTrain(std::string_view body, std::string_view content_type,
               const fabloc::server::QueryParams& params) {
  fabloc::server::TrainingInput input;
  if (fabloc::Status s =
          fabloc::server::DecodeTrainingInput(body, content_type, params, kSite, &input);
      !s.ok()) {
    // A CSV body's errors may be a training limit (RESOURCE_EXHAUSTED): checked by its own target.
    if (content_type == "application/json") CheckRefusal(s);
    return;
  }
  CheckTrainingInput(input);
}

// "a=1&b=2" as query parameters (no percent-decoding: the HTTP layer has done it).
fabloc::server::QueryParams ParseQuery(std::string_view query) {
  fabloc::server::QueryParams params;
  while (!query.empty()) {
    const size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    const size_t eq = pair.find('=');
    params.emplace(std::string(pair.substr(0, eq)),
                   eq == std::string_view::npos ? "" : std::string(pair.substr(eq + 1)));
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return params;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  FuzzLocalize(input);
  FuzzTrain(input, "application/json", {});
  const size_t newline = input.find('\n');
  if (newline != std::string_view::npos) {
    FuzzTrain(input.substr(newline + 1), "text/csv", ParseQuery(input.substr(0, newline)));
  }
  return 0;
}
