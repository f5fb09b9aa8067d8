// libFuzzer target: the HTTP facade's request decoding, from JSON bytes to checked core input.
//
// Every input is decoded as the body of POST /v1/sites/{site}:localize (LocalizeRequest) and of
// POST /v1/sites/{site}:train (TrainBody), in the proto3 JSON mapping, then put through the same
// validation and conversion the server runs. Contract: the decoder never crashes; a request the
// checks accept is answered by a real (tiny) model; a refused one is INVALID_ARGUMENT with a
// message; accepted readings are finite, in range, and unique per scan.
#include <google/protobuf/util/json_util.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <set>
#include <string>
#include <string_view>

#include "fabloc/v1/localizer.pb.h"
#include "server/proto_convert.h"
#include "server/request_validation.h"
#include "server/training_input.h"
#include "tests/fuzz/tiny_site.h"

namespace {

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

bool Decode(std::string_view json, google::protobuf::Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  return google::protobuf::util::JsonStringToMessage(std::string(json), message, options).ok();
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

void FuzzLocalize(std::string_view json) {
  static const std::shared_ptr<const fabloc::SiteModel> model = fabloc::fuzz::TrainTinySite();
  fabloc::v1::LocalizeRequest request;
  if (!Decode(json, &request)) return;
  if (fabloc::Status s = fabloc::server::ValidateSiteName(request.site()); !s.ok()) {
    CheckRefusal(s);
    return;
  }
  CheckSiteName(request.site());
  auto options = fabloc::server::LocalizeOptionsFromProto(request);
  if (!options.ok()) return CheckRefusal(options.status());
  auto readings = fabloc::server::ReadingsFromProto(request.readings(), "", false);
  if (!readings.ok()) return CheckRefusal(readings.status());
  Check(!readings->empty(), "an accepted scan has readings");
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
  std::string out;
  Check(google::protobuf::util::MessageToJsonString(response, &out).ok(), "answer encodes");
}

void FuzzTrain(std::string_view json) {
  fabloc::v1::TrainBody body;
  if (!Decode(json, &body)) return;
  fabloc::server::TrainingInput input;
  if (fabloc::Status s = input.SetHeader(body.site(), body.options()); !s.ok()) {
    CheckRefusal(s);
    return;
  }
  CheckSiteName(input.site());
  auto options = fabloc::server::TrainOptionsFromProto(input.options());
  if (!options.ok()) return CheckRefusal(options.status());
  Check(options->bins.Validate().ok(), "accepted bins are valid");
  if (options->detector) Check(options->detector->Validate().ok(), "accepted detector is valid");
  if (fabloc::Status s = input.AddScans(body.scans()); !s.ok()) return CheckRefusal(s);
  Check(input.scans().size() == static_cast<size_t>(body.scans_size()), "every scan kept");
  for (const fabloc::LabelledScan& scan : input.scans()) {
    CheckReadings(scan.readings);
    Check(std::isfinite(scan.location.x) && std::isfinite(scan.location.y), "finite location");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view json(reinterpret_cast<const char*>(data), size);
  FuzzLocalize(json);
  FuzzTrain(json);
  return 0;
}
