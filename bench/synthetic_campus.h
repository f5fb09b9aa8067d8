// Synthetic sites k times the size of a real one: k copies of a campus, each with its own access
// points (BSSIDs prefixed "c<i>-"), its own buildings (ids offset by the campus's building count),
// its own users and phones, and its own ground (positions shifted 10 km east per copy), so the
// copies share nothing and a site of k copies has k times the scans, access points and places.
//
// The scale benchmark builds them in memory; WriteUjiCsv writes one as a UJIIndoorLoc CSV for
// measuring `fabloc eval` (which loads, trains and localizes) on it.
#pragma once

#include <string>
#include <vector>

#include "core/scan.h"
#include "core/status.h"

namespace fabloc::bench {

// `copies` copies of `campus` (copy 0 is the campus itself). Every `keep_every`-th scan of each copy
// is kept (1: all), so a test set can be built the same way from a test campus.
std::vector<LabelledScan> ReplicateCampus(const std::vector<LabelledScan>& campus, int copies,
                                          size_t keep_every = 1);

// `scans` in the UJIIndoorLoc layout: one WAP column per BSSID (every BSSID starts "WAP" or is
// given that prefix), 100 for "not heard", then LONGITUDE, LATITUDE, FLOOR, BUILDINGID, USERID,
// PHONEID, TIMESTAMP. Streams rows to the file, whatever its size.
Status WriteUjiCsv(const std::vector<LabelledScan>& scans, const std::string& path);

}  // namespace fabloc::bench
