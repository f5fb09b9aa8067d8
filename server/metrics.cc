// Metrics: counters, histograms and the Prometheus text exposition.
#include "server/metrics.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "core/query_scratch.h"
#include "core/site_model.h"
#include "server/process_metrics.h"

namespace fabloc::server {
namespace {

// Escapes a label value (backslash, quote, newline) per the exposition format.
std::string Esc(std::string_view v) {
  std::string out;
  out.reserve(v.size());
  for (char c : v) {
    if (c == '\\' || c == '"') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

// The shortest of 15 to 17 digits that reads back as `v` ("0.00025", not "0.00025000000000000001").
std::string Num(double v) {
  char buf[32];
  for (int digits = 15; digits < 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) return buf;
  }
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

void Metrics::Record(std::string_view protocol, std::string_view method, std::string_view site,
                     StatusCode code, double seconds) {
  size_t bucket = std::lower_bound(kBuckets.begin(), kBuckets.end(), seconds) - kBuckets.begin();
  const auto count_key = std::make_tuple(protocol, method, site, code);
  const auto series_key = std::make_tuple(protocol, method, site);
  MutexLock lock(&mu_);
  auto count = counts_.find(count_key);
  if (count == counts_.end()) {
    count = counts_.emplace(std::make_tuple(std::string(protocol), std::string(method),
                                            std::string(site), code), 0).first;
  }
  ++count->second;
  auto series = latency_.find(series_key);
  if (series == latency_.end()) {
    series = latency_.emplace(std::make_tuple(std::string(protocol), std::string(method),
                                              std::string(site)), Histogram{}).first;
  }
  Histogram& h = series->second;
  if (bucket < kBuckets.size()) ++h.buckets[bucket];
  ++h.count;
  h.sum += seconds;
}

std::string Metrics::Render(const std::vector<PoolGauges>& pools,
                            const std::vector<SiteSnapshot>& sites) const {
  std::string out;
  out.reserve(4096);
  {
    MutexLock lock(&mu_);
    out += "# HELP fabloc_requests_total Requests answered, by protocol, method, site and code.\n";
    out += "# TYPE fabloc_requests_total counter\n";
    for (const auto& [key, n] : counts_) {
      const auto& [protocol, method, site, code] = key;
      out += "fabloc_requests_total{protocol=\"" + Esc(protocol) + "\",method=\"" + Esc(method) +
             "\",site=\"" + Esc(site) + "\",code=\"" + StatusCodeName(code) + "\"} " +
             std::to_string(n) + "\n";
    }
    out += "# HELP fabloc_request_duration_seconds Time from receipt to answer.\n";
    out += "# TYPE fabloc_request_duration_seconds histogram\n";
    for (const auto& [key, h] : latency_) {
      const auto& [protocol, method, site] = key;
      std::string labels =
          "protocol=\"" + Esc(protocol) + "\",method=\"" + Esc(method) + "\",site=\"" + Esc(site) + "\"";
      uint64_t cumulative = 0;
      for (size_t i = 0; i < kBuckets.size(); ++i) {
        cumulative += h.buckets[i];
        out += "fabloc_request_duration_seconds_bucket{" + labels + ",le=\"" + Num(kBuckets[i]) +
               "\"} " + std::to_string(cumulative) + "\n";
      }
      out += "fabloc_request_duration_seconds_bucket{" + labels + ",le=\"+Inf\"} " +
             std::to_string(h.count) + "\n";
      out += "fabloc_request_duration_seconds_sum{" + labels + "} " + Num(h.sum) + "\n";
      out += "fabloc_request_duration_seconds_count{" + labels + "} " + std::to_string(h.count) + "\n";
    }
  }
  out += "# HELP fabloc_queue_depth Tasks waiting for a thread of a pool.\n";
  out += "# TYPE fabloc_queue_depth gauge\n";
  for (const PoolGauges& p : pools) {
    out += "fabloc_queue_depth{pool=\"" + p.pool + "\"} " + std::to_string(p.queue_depth) + "\n";
  }
  out += "# HELP fabloc_queue_capacity Tasks that may wait for a thread of a pool; beyond it a request is refused.\n";
  out += "# TYPE fabloc_queue_capacity gauge\n";
  for (const PoolGauges& p : pools) {
    out += "fabloc_queue_capacity{pool=\"" + p.pool + "\"} " + std::to_string(p.queue_capacity) + "\n";
  }
  out += "# HELP fabloc_pool_threads Threads of a pool.\n";
  out += "# TYPE fabloc_pool_threads gauge\n";
  for (const PoolGauges& p : pools) {
    out += "fabloc_pool_threads{pool=\"" + p.pool + "\"} " + std::to_string(p.threads) + "\n";
  }
  out += "# HELP fabloc_busy_threads Threads of a pool running a task.\n";
  out += "# TYPE fabloc_busy_threads gauge\n";
  for (const PoolGauges& p : pools) {
    out += "fabloc_busy_threads{pool=\"" + p.pool + "\"} " + std::to_string(p.busy_threads) + "\n";
  }
  out += "# HELP fabloc_rejected_total Tasks refused because the pool was full.\n";
  out += "# TYPE fabloc_rejected_total counter\n";
  for (const PoolGauges& p : pools) {
    out += "fabloc_rejected_total{pool=\"" + p.pool + "\"} " + std::to_string(p.rejected) + "\n";
  }
  // The engine's buffers (about 2 MB a set for UJIIndoorLoc) grow with this, not with threads.
  out += "# HELP fabloc_engine_scratch_sets Sets of the engine's reusable buffers, each lent to one "
         "localize or training query at a time: as many as ever ran at once.\n";
  out += "# TYPE fabloc_engine_scratch_sets gauge\n";
  out += "fabloc_engine_scratch_sets " + std::to_string(CountQueryScratchSets().lent_sets) + "\n";
  size_t loaded = 0;
  for (const SiteSnapshot& s : sites) loaded += s.served != nullptr;
  out += "# HELP fabloc_sites_loaded Sites with a model in memory.\n";
  out += "# TYPE fabloc_sites_loaded gauge\n";
  out += "fabloc_sites_loaded " + std::to_string(loaded) + "\n";
  out += "# HELP fabloc_site_model_bytes Resident bytes of each loaded model.\n";
  out += "# TYPE fabloc_site_model_bytes gauge\n";
  for (const SiteSnapshot& s : sites) {
    if (s.served == nullptr) continue;
    out += "fabloc_site_model_bytes{site=\"" + Esc(s.name) + "\",version=\"" +
           Esc(s.served->version) + "\"} " + std::to_string(s.served->memory_bytes) + "\n";
  }
  out += "# HELP fabloc_site_state 1 for the state each site is in.\n";
  out += "# TYPE fabloc_site_state gauge\n";
  for (const SiteSnapshot& s : sites) {
    out += "fabloc_site_state{site=\"" + Esc(s.name) + "\",state=\"" + SiteStateName(s.state) +
           "\"} 1\n";
  }
  out += "# HELP fabloc_site_error 1 when the site's last load or training failed (GET /v1/sites/{site} says "
         "why; a serving site keeps its model), else 0.\n";
  out += "# TYPE fabloc_site_error gauge\n";
  for (const SiteSnapshot& s : sites) {
    out += "fabloc_site_error{site=\"" + Esc(s.name) + "\"} " + (s.error.empty() ? "0" : "1") + "\n";
  }
  out += "# HELP fabloc_build_info 1, labelled with this server's release and the model file format it writes.\n";
  out += "# TYPE fabloc_build_info gauge\n";
  out += std::string("fabloc_build_info{version=\"") + FABLOC_VERSION + "\",model_format=\"" +
         std::to_string(ModelFileFormat()) + "\"} 1\n";
  out += ProcessMetricsText();
  return out;
}

}  // namespace fabloc::server
