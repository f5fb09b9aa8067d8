// LocalizeScanJson: the common body of POST /v1/sites/{site}:localize read straight into the
// engine's scan (a LocalizeScan), without building a LocalizeRequest first.
//
// The general decoder (DecodeLocalizeRequest, server/http_request_decoding.h, through the
// reflective proto3 JSON reader) stays the reference. This one reads only the shape clients send:
// the LocalizeRequest fields by their JSON or proto names, each once; strings of printable ASCII
// without escapes; numbers as JSON numbers (timestampMs also as a string of digits); the answer mode
// by name or number; and only a request the service's checks of readings and options accept. Any
// other body, valid or not, is handed back to the general decoder, so the JSON mapping and every
// error message stay that decoder's by construction. What this accepts it reads exactly as the
// general decoder and the service's conversions would (tests/server/localize_scan_json_test.cc and
// the fuzz_http_request_decoding target compare the two).
#pragma once

#include <string_view>

#include "server/localizer_service.h"

namespace fabloc::server {

// Reads `body` into `scan` (whose memory is reused: its strings and readings keep their capacity)
// with the site `path_site`. False when the body is not in the common shape, or would be refused:
// decode it with DecodeLocalizeRequest then (`scan` is then unspecified).
bool DecodeLocalizeScan(std::string_view body, std::string_view path_site, LocalizeScan* scan);

}  // namespace fabloc::server
