// Checks on what callers send: site names and WiFi readings. Messages name the field and the value.
//
// Site names become directory names under --model-dir, so they are restricted to a safe alphabet:
// 1 to 63 characters of [a-z0-9_-], starting with a letter or digit ("campus-a", "ujiindoorloc").
// No dot and no slash can appear, so no name can escape the model directory.
#pragma once

#include <string_view>

#include "core/status.h"

namespace fabloc::server {

inline constexpr size_t kMaxSiteNameLength = 63;
inline constexpr size_t kMaxBssidLength = 64;
inline constexpr size_t kMaxReadingsPerScan = 4096;
inline constexpr double kMinRssiDbm = -200.0;
inline constexpr double kMaxRssiDbm = 0.0;

bool IsValidSiteName(std::string_view site);

// INVALID_ARGUMENT naming `field` ("site: ...") when `site` is empty or not a valid name.
Status ValidateSiteName(std::string_view site, std::string_view field = "site");

// One reading at `path` ("readings[3]"): BSSID non-empty and at most 64 bytes; RSSI finite and in
// [-200, 0] dBm ("readings[3].rssi_dbm: NaN is not a valid RSSI").
Status ValidateReading(std::string_view bssid, double rssi_dbm, std::string_view path);

}  // namespace fabloc::server
