// The plain data a WiFi fingerprint is made of: readings, locations and labelled scans.
//
// These types cross every layer (CSV loader, engine, server, client), so they hold values only.
// Positions are doubles: UTM-like northings of ~4.8e6 m lose half a metre in a float.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace fabloc {

// One access point heard in a scan.
struct Reading {
  std::string bssid;
  double rssi_dbm = 0.0;
};

// Where a scan was taken: building and floor ids, and a metric position (metres).
struct Location {
  int32_t building = 0;
  int32_t floor = 0;
  double x = 0.0;
  double y = 0.0;
};

// A training scan: readings plus where it was taken and who took it.
// user_id and phone_id are -1 when unknown; they drive user/phone-held-out validation.
struct LabelledScan {
  std::vector<Reading> readings;
  Location location;
  int32_t user_id = -1;
  int32_t phone_id = -1;
  int64_t timestamp = 0;
};

}  // namespace fabloc
