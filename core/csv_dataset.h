// Loading UJIIndoorLoc-layout CSV files (plain or gzip) into labelled scans.
//
// Layout: a header row; columns named WAPnnn (any number, any names starting with "WAP") hold RSSI
// in dBm with 100 meaning "not heard"; the column named WAPnnn is the access point whose BSSID is
// the string "WAPnnn". Then LONGITUDE, LATITUDE (metres), FLOOR, BUILDINGID, and optionally
// SPACEID, RELATIVEPOSITION, USERID, PHONEID, TIMESTAMP, in any order.
//
// A malformed file is an error naming the file (source name), the line and the column; no row is
// ever skipped silently.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

// The "not heard" marker of the UJIIndoorLoc layout.
inline constexpr double kUjiNotHeard = 100.0;

// Parses CSV text already in memory. `source_name` names it in error messages.
StatusOr<std::vector<LabelledScan>> ParseUjiCsv(std::string_view text, std::string_view source_name);

// Reads a file, gunzipping it when it is gzip-compressed (detected by content, not by name). The
// file is streamed: memory holds the scans, not the text.
StatusOr<std::vector<LabelledScan>> LoadUjiCsvFile(const std::string& path);

// Reads a whole file into memory, gunzipping it when it is gzip-compressed.
StatusOr<std::string> ReadMaybeGzipFile(const std::string& path);

}  // namespace fabloc
