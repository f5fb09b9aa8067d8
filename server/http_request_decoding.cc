// HTTP request decoding: JSON and CSV bodies and query parameters into service input.
#include "server/http_request_decoding.h"

#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/csv_dataset.h"
#include "server/proto_json.h"
#include "server/request_validation.h"

namespace fabloc::server {
namespace {

// The CSV loader takes any header name before LONGITUDE as an access point, so its readings still
// need the checks every API applies to a reading (a BSSID of at most 64 bytes, an RSSI in range).
Status CheckCsvReadings(const std::vector<LabelledScan>& scans) {
  for (size_t i = 0; i < scans.size(); ++i) {
    for (const Reading& reading : scans[i].readings) {
      Status valid = ValidateReading(reading.bssid, reading.rssi_dbm, "reading");
      if (!valid.ok()) return valid.WithContext("request body (CSV), scan " + std::to_string(i + 1));
    }
  }
  return Status::Ok();
}

constexpr std::string_view kBody = "request body";

// The body's site must be empty or the path's.
Status CheckBodySite(const std::string& body_site, std::string_view path_site, const char* field) {
  if (body_site.empty() || body_site == path_site) return Status::Ok();
  return Status::InvalidArgument(std::string(field) + ": '" + body_site.substr(0, 64) +
                                 "' differs from the site in the path, '" +
                                 std::string(path_site.substr(0, 64)) + "'");
}

}  // namespace

Status DecodeLocalizeRequest(std::string_view body, std::string_view path_site,
                             v1::LocalizeRequest* request) {
  FABLOC_RETURN_IF_ERROR(ParseProtoJson(body, kBody, request));
  FABLOC_RETURN_IF_ERROR(CheckBodySite(request->site(), path_site, "site"));
  request->set_site(std::string(path_site));
  return Status::Ok();
}

Status DecodeLocalizeBatchRequest(std::string_view body, std::string_view path_site,
                                  v1::LocalizeBatchRequest* request) {
  FABLOC_RETURN_IF_ERROR(ParseProtoJson(body, kBody, request));
  FABLOC_RETURN_IF_ERROR(CheckBodySite(request->site(), path_site, "site"));
  request->set_site(std::string(path_site));
  return Status::Ok();
}

Status TrainOptionsFromQuery(const QueryParams& params, v1::TrainOptions* options) {
  const google::protobuf::Descriptor* descriptor = v1::TrainOptions::descriptor();
  for (const auto& [key, value] : params) {
    const google::protobuf::FieldDescriptor* field = descriptor->FindFieldByName(key);
    if (field == nullptr) field = descriptor->FindFieldByCamelcaseName(key);
    if (field == nullptr) {
      return Status::InvalidArgument("query parameter '" + key.substr(0, 64) +
                                     "': not a training option (see TrainOptions)");
    }
    nlohmann::json one = nlohmann::json::object();
    if (field->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_BOOL) {
      if (value != "true" && value != "false" && value != "1" && value != "0") {
        return Status::InvalidArgument("query parameter '" + key + "': '" + value.substr(0, 64) +
                                       "' is not a boolean (true or false)");
      }
      one[field->json_name()] = value == "true" || value == "1";
    } else {
      one[field->json_name()] = value;  // proto3 JSON takes numbers as strings too
    }
    v1::TrainOptions parsed;
    const std::string json = one.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    if (!ParseProtoJson(json, "query", &parsed).ok()) {
      return Status::InvalidArgument("query parameter '" + key + "': '" + value.substr(0, 64) +
                                     "' is not a valid " + std::string(field->type_name()));
    }
    options->MergeFrom(parsed);
  }
  return Status::Ok();
}

Status DecodeTrainingInput(std::string_view body, std::string_view content_type,
                           const QueryParams& params, std::string_view path_site,
                           TrainingInput* input) {
  if (content_type.rfind("text/csv", 0) == 0) {
    v1::TrainOptions options;
    FABLOC_RETURN_IF_ERROR(TrainOptionsFromQuery(params, &options));
    FABLOC_RETURN_IF_ERROR(input->SetHeader(path_site, options));
    StatusOr<std::vector<LabelledScan>> scans = ParseUjiCsv(body, "request body (CSV)");
    if (!scans.ok()) return scans.status();
    FABLOC_RETURN_IF_ERROR(CheckCsvReadings(*scans));
    return input->AddScans(std::move(*scans));
  }
  // A TrainBody {site, options, scans}, or the whole stream as one TrainRequest {header, scans}.
  const bool stream_shaped = body.find("\"header\"") != std::string_view::npos;
  v1::TrainBody train_body;
  v1::TrainRequest stream;
  auto parse = [&](bool as_stream) {
    return as_stream ? ParseProtoJson(body, kBody, &stream) : ParseProtoJson(body, kBody, &train_body);
  };
  Status parsed = parse(stream_shaped);
  if (!parsed.ok()) {
    // The first parse may have half-filled its message; only the second one counts.
    stream.Clear();
    train_body.Clear();
    if (!parse(!stream_shaped).ok()) return parsed;
  }
  const bool is_stream = stream.has_header() || stream.scans_size() > 0;
  v1::TrainOptions options = is_stream ? stream.header().options() : train_body.options();
  FABLOC_RETURN_IF_ERROR(TrainOptionsFromQuery(params, &options));
  FABLOC_RETURN_IF_ERROR(is_stream ? CheckBodySite(stream.header().site(), path_site, "header.site")
                                   : CheckBodySite(train_body.site(), path_site, "site"));
  FABLOC_RETURN_IF_ERROR(input->SetHeader(path_site, options));
  return input->AddScans(is_stream ? stream.scans() : train_body.scans());
}

}  // namespace fabloc::server
