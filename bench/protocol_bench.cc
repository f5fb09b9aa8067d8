// The HTTP localize body read two ways, on 1,000 scans of UJIIndoorLoc written as wrk sends them
// (tools/wrk/make_localize_bodies.py): the general proto3 JSON decoder into a LocalizeRequest, then
// the service's conversions to the engine's readings and options (the reference), against the lean
// reader straight into a LocalizeScan (server/localize_scan_json.h), as the HTTP facade reads
// the common body. Each reuses its message or scan, as the facade does.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "bench/bench_support.h"
#include "server/http_request_decoding.h"
#include "server/localize_scan_json.h"
#include "server/proto_convert.h"

namespace fabloc {
namespace {

const std::vector<std::string>& Bodies() {
  static const std::vector<std::string> bodies = [] {
    std::vector<const LabelledScan*> scans;  // those with a reading, as the script keeps them
    for (const LabelledScan& scan : bench::UjiScans()) {
      if (!scan.readings.empty()) scans.push_back(&scan);
    }
    std::vector<std::string> out;
    const size_t count = std::min<size_t>(1000, scans.size());
    for (size_t k = 0; k < count; ++k) {
      const LabelledScan& scan = *scans[k * scans.size() / count];
      std::string body = "{\"readings\":[";
      for (size_t i = 0; i < scan.readings.size(); ++i) {
        char rssi[32];
        std::snprintf(rssi, sizeof rssi, "%.1f", scan.readings[i].rssi_dbm);
        if (i > 0) body += ',';
        body += "{\"bssid\":\"" + scan.readings[i].bssid + "\",\"rssiDbm\":" + rssi + "}";
      }
      body += "]}";
      out.push_back(std::move(body));
    }
    return out;
  }();
  return bodies;
}

void BM_DecodeGeneral(benchmark::State& state) {
  const std::vector<std::string>& bodies = Bodies();
  v1::LocalizeRequest request;
  size_t i = 0;
  for (auto _ : state) {
    request.Clear();
    const std::string& body = bodies[i++ % bodies.size()];
    if (Status s = server::DecodeLocalizeRequest(body, "ujiindoorloc", &request); !s.ok()) {
      state.SkipWithError(s.ToString().c_str());
      break;
    }
    StatusOr<LocalizeOptions> options = server::LocalizeOptionsFromProto(request);
    StatusOr<std::vector<Reading>> readings = server::ReadingsFromProto(request.readings(), "", false);
    if (!options.ok() || !readings.ok()) {
      state.SkipWithError(readings.ok() ? options.status().ToString().c_str() : readings.status().ToString().c_str());
      break;
    }
    benchmark::DoNotOptimize(readings);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DecodeGeneral);

void BM_DecodeLean(benchmark::State& state) {
  const std::vector<std::string>& bodies = Bodies();
  server::LocalizeScan scan;
  size_t i = 0;
  for (auto _ : state) {
    const std::string& body = bodies[i++ % bodies.size()];
    if (!server::DecodeLocalizeScan(body, "ujiindoorloc", &scan)) {
      state.SkipWithError(("handed back: " + body.substr(0, 200)).c_str());
      break;
    }
    benchmark::DoNotOptimize(scan.readings.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DecodeLean);

}  // namespace
}  // namespace fabloc

BENCHMARK_MAIN();
