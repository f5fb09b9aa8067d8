// Checks on site names and readings.
#include "server/request_validation.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace fabloc::server {
namespace {

bool IsNameChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
}

std::string Quote(std::string_view s) {
  std::string out = "'";
  for (char c : s.substr(0, 80)) {
    unsigned char u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) {
      out += '?';
    } else {
      out += c;
    }
  }
  if (s.size() > 80) out += "...";
  return out + "'";
}

}  // namespace

bool IsValidSiteName(std::string_view site) {
  if (site.empty() || site.size() > kMaxSiteNameLength) return false;
  if (site[0] == '_' || site[0] == '-') return false;
  for (char c : site) {
    if (!IsNameChar(c)) return false;
  }
  return true;
}

Status ValidateSiteName(std::string_view site, std::string_view field) {
  if (site.empty()) return Status::InvalidArgument(std::string(field) + ": missing site name");
  if (IsValidSiteName(site)) return Status::Ok();
  return Status::InvalidArgument(std::string(field) + ": " + Quote(site) +
                                 " is not a valid site name (1 to 63 characters of a-z, 0-9, '_' "
                                 "and '-', starting with a letter or digit)");
}

Status ValidateReading(std::string_view bssid, double rssi_dbm, std::string_view path) {
  if (bssid.empty()) return Status::InvalidArgument(std::string(path) + ".bssid: empty");
  if (bssid.size() > kMaxBssidLength) {
    return Status::InvalidArgument(std::string(path) + ".bssid: " + std::to_string(bssid.size()) +
                                   " bytes long; at most 64 are allowed");
  }
  if (std::isnan(rssi_dbm)) {
    return Status::InvalidArgument(std::string(path) + ".rssi_dbm: NaN is not a valid RSSI");
  }
  if (std::isinf(rssi_dbm)) {
    return Status::InvalidArgument(std::string(path) + ".rssi_dbm: " +
                                   (rssi_dbm > 0 ? "Infinity" : "-Infinity") +
                                   " is not a valid RSSI");
  }
  if (rssi_dbm < kMinRssiDbm || rssi_dbm > kMaxRssiDbm) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", rssi_dbm);
    return Status::InvalidArgument(std::string(path) + ".rssi_dbm: " + buf +
                                   " dBm is outside the valid RSSI range [-200, 0]");
  }
  return Status::Ok();
}

}  // namespace fabloc::server
