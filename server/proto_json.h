// ProtoJson: the proto3 JSON mapping of the API's messages, read and written directly.
//
// protobuf's JsonStringToMessage and MessageToJsonString go through the binary format and a type
// resolver, and cost more CPU than the engine's answer to a localize request. These read JSON
// straight into a message and write a message straight out, through reflection, so a field another
// change adds to the proto is covered without touching this code. The mapping is protobuf's:
//   - out: lowerCamelCase names; every singular field without presence, default or not
//     (always_print_primitive_fields); a message or proto3 `optional` field only when set;
//     repeated fields as lists ([] when empty); 64-bit integers as strings; enums by name (a
//     number not in the enum as that number); NaN and infinities as "NaN", "Infinity",
//     "-Infinity"; bytes in base64.
//   - in: the lowerCamelCase or the proto name; 64-bit (and 32-bit) integers as numbers or strings;
//     floating point as numbers or strings, including "NaN", "Infinity", "-Infinity"; enums by name
//     or number; `null` as the field's default (absent); bytes in standard or URL-safe base64.
// Refused, with the path of the field ("readings[2].rssi_dbm") in the message: anything RFC 8259
// calls invalid (raw control characters U+0000-U+001F in a string, invalid UTF-8, lone
// surrogates, trailing data), an unknown or repeated field, a value of the wrong type, an integer
// out of its field's range or with a fraction. Not supported, because the API has none: map fields
// and the well-known types (Timestamp, Any, wrappers), which are refused when met.
#pragma once

#include <string>
#include <string_view>

#include <google/protobuf/message.h>

#include "core/status.h"

namespace fabloc::server {

// Merges the JSON object `json` into `message` (clear it first for a fresh parse). An empty or
// all-whitespace `json` reads as {}. Errors are INVALID_ARGUMENT and start with `what` ("request
// body: readings[0].rssi_dbm: ..."). On error `message` may be partly filled.
Status ParseProtoJson(std::string_view json, std::string_view what,
                      google::protobuf::Message* message);

// Appends `message` in the JSON mapping to `out`, without whitespace.
void AppendProtoJson(const google::protobuf::Message& message, std::string* out);

inline std::string ProtoToJson(const google::protobuf::Message& message) {
  std::string out;
  AppendProtoJson(message, &out);
  return out;
}

}  // namespace fabloc::server
