// HTTP request decoding: a request's body, Content-Type and query parameters turned into the
// LocalizeRequest or TrainingInput the service takes. Free of httplib, so the fuzzer and the unit
// tests drive exactly what the HTTP facade runs.
//
// Bodies are read in the proto3 JSON mapping (server/proto_json.h): lowerCamelCase or proto
// names, unknown fields refused. Errors are INVALID_ARGUMENT naming the field, the query
// parameter or the place in the body.
#pragma once

#include <map>
#include <string>
#include <string_view>

#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"
#include "server/training_input.h"

namespace fabloc::server {

// Query parameters as the HTTP layer hands them over (name -> value, a name may repeat).
using QueryParams = std::multimap<std::string, std::string>;

// The body of POST /v1/sites/{site}:localize ("" reads as {}) merged into `request`, whose site
// becomes `path_site`; a site in the body must be empty or equal to it.
Status DecodeLocalizeRequest(std::string_view body, std::string_view path_site,
                             v1::LocalizeRequest* request);

// The body of POST /v1/sites/{site}:localizeBatch, read the same way: the batch's site becomes
// `path_site` (each scan's own site is checked by the service).
Status DecodeLocalizeBatchRequest(std::string_view body, std::string_view path_site,
                                  v1::LocalizeBatchRequest* request);

// TrainOptions fields given as query parameters (?pzge=0.3&seed=7), by proto or JSON name,
// merged into `options`.
Status TrainOptionsFromQuery(const QueryParams& params, v1::TrainOptions* options);

// The TrainingInput of POST /v1/sites/{site}:train. A `text/csv` body is a UJIIndoorLoc CSV with
// its options in the query; any other body is JSON, a TrainBody {site, options, scans} or the
// whole Train stream as one TrainRequest {header, scans}, whose options the query may override.
Status DecodeTrainingInput(std::string_view body, std::string_view content_type,
                           const QueryParams& params, std::string_view path_site,
                           TrainingInput* input);

}  // namespace fabloc::server
