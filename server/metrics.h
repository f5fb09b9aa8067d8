// Metrics: the server's Prometheus counters and histograms, and their text exposition.
//
// Exposed at GET /metrics:
//   fabloc_requests_total{protocol,method,site,code}           counter
//   fabloc_request_duration_seconds{protocol,method,site}       histogram
//   fabloc_queue_depth{pool}, fabloc_queue_capacity{pool}, fabloc_busy_threads{pool},
//   fabloc_rejected_total{pool}                                 gauges / counter of the dispatchers
//   fabloc_sites_loaded, fabloc_site_model_bytes{site,version}, fabloc_site_state{site,state},
//   fabloc_site_error{site}                                     gauges of the sites
//   fabloc_engine_scratch_sets                                  gauge (core/query_scratch.h)
//   fabloc_build_info{version,model_format}                     1: the release and model format
//   process_cpu_seconds_total, process_resident_memory_bytes, process_start_time_seconds, ...
//                                                               the process (process_metrics.h)
// The `site` label holds only names of sites that exist (other requests count as site="");
// unknown names a caller makes up cannot grow the series without bound.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "core/status.h"
#include "server/thread_annotations.h"
#include "server/site_registry.h"

namespace fabloc::server {

// Dispatcher figures sampled when /metrics is scraped.
struct PoolGauges {
  std::string pool;  // "localize", "train"
  size_t queue_depth = 0;
  size_t queue_capacity = 0;
  size_t busy_threads = 0;
  int threads = 0;
  uint64_t rejected = 0;
};

// Thread-safe. Record() takes one short lock.
class Metrics {
 public:
  static constexpr std::array<double, 16> kBuckets = {
      0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
      0.05,   0.1,     0.25,   0.5,   1.0,    5.0,   30.0, 300.0};

  void Record(std::string_view protocol, std::string_view method, std::string_view site,
              StatusCode code, double seconds);

  // The Prometheus text format (version 0.0.4) of everything recorded, the given gauges and the
  // process's own figures.
  std::string Render(const std::vector<PoolGauges>& pools,
                     const std::vector<SiteSnapshot>& sites) const;

 private:
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> buckets{};  // non-cumulative
    uint64_t count = 0;
    double sum = 0.0;
  };
  using SeriesKey = std::tuple<std::string, std::string, std::string>;  // protocol, method, site
  using CountKey = std::tuple<std::string, std::string, std::string, StatusCode>;

  // Orders stored keys and string_view lookups by the same views, so a series seen before is found
  // without allocating. (Comparing a tuple of strings with one of string_views directly is not
  // accepted by every compiler's standard library.)
  struct ViewLess {
    using is_transparent = void;
    template <typename A, typename B>
    bool operator()(const A& a, const B& b) const {
      return Views(a) < Views(b);
    }
    template <typename... Elements>
    static auto Views(const std::tuple<Elements...>& key) {
      return std::apply([](const auto&... e) { return std::make_tuple(View(e)...); }, key);
    }
    static std::string_view View(std::string_view s) { return s; }
    static StatusCode View(StatusCode code) { return code; }
  };

  mutable Mutex mu_;
  std::map<CountKey, uint64_t, ViewLess> counts_ FABLOC_GUARDED_BY(mu_);
  std::map<SeriesKey, Histogram, ViewLess> latency_ FABLOC_GUARDED_BY(mu_);
};

}  // namespace fabloc::server
