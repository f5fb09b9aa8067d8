// Synthetic sites made of copies of a campus, and their UJIIndoorLoc CSV.
#include "bench/synthetic_campus.h"

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <unordered_map>

namespace fabloc::bench {
namespace {

constexpr double kCopyOffsetMetres = 10'000.0;

}  // namespace

std::vector<LabelledScan> ReplicateCampus(const std::vector<LabelledScan>& campus, int copies,
                                          size_t keep_every) {
  int32_t buildings = 0, users = 0, phones = 0;
  for (const LabelledScan& s : campus) {
    buildings = std::max(buildings, s.location.building + 1);
    users = std::max(users, s.user_id + 1);
    phones = std::max(phones, s.phone_id + 1);
  }
  std::vector<LabelledScan> out;
  out.reserve(campus.size() / std::max<size_t>(keep_every, 1) * copies + copies);
  for (int c = 0; c < copies; ++c) {
    const std::string prefix = "c" + std::to_string(c) + "-";
    for (size_t i = 0; i < campus.size(); i += std::max<size_t>(keep_every, 1)) {
      LabelledScan scan = campus[i];
      if (c > 0) {
        for (Reading& r : scan.readings) r.bssid = prefix + r.bssid;
        scan.location.building += c * buildings;
        scan.location.x += c * kCopyOffsetMetres;
        if (scan.user_id >= 0) scan.user_id += c * users;
        if (scan.phone_id >= 0) scan.phone_id += c * phones;
      }
      out.push_back(std::move(scan));
    }
  }
  return out;
}

Status WriteUjiCsv(const std::vector<LabelledScan>& scans, const std::string& path) {
  std::map<std::string, size_t> columns;
  for (const LabelledScan& s : scans) {
    for (const Reading& r : s.readings) columns.emplace(r.bssid, 0);
  }
  std::vector<std::string> names;
  names.reserve(columns.size());
  for (auto& [bssid, index] : columns) {
    index = names.size();
    names.push_back(bssid.rfind("WAP", 0) == 0 ? bssid : "WAP" + bssid);
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "wb"), &std::fclose);
  if (!f) return Status::InvalidArgument(path + ": cannot create: " + std::strerror(errno));
  std::string line;
  for (const std::string& name : names) line += name + ",";
  line += "LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID,TIMESTAMP\n";
  std::fwrite(line.data(), 1, line.size(), f.get());
  std::vector<double> row(names.size());
  char number[64];
  for (const LabelledScan& s : scans) {
    std::fill(row.begin(), row.end(), 100.0);
    for (const Reading& r : s.readings) row[columns[r.bssid]] = r.rssi_dbm;
    line.clear();
    for (double v : row) {
      auto [end, ec] = std::to_chars(number, number + sizeof number, v);
      line.append(number, ec == std::errc() ? end : number);
      line += ',';
    }
    std::snprintf(number, sizeof number, "%.4f,%.4f,%d,%d,%d,%d,%lld\n", s.location.x,
                  s.location.y, s.location.floor, s.location.building, s.user_id, s.phone_id,
                  static_cast<long long>(s.timestamp));
    line += number;
    if (std::fwrite(line.data(), 1, line.size(), f.get()) != line.size()) {
      return Status::InvalidArgument(path + ": cannot write: " + std::strerror(errno));
    }
  }
  if (std::fflush(f.get()) != 0) {
    return Status::InvalidArgument(path + ": cannot write: " + std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace fabloc::bench
