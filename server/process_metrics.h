// The process's own figures in Prometheus's standard names (process_cpu_seconds_total,
// process_resident_memory_bytes, process_start_time_seconds, process_open_fds, ...), read from
// /proc/self at each scrape. Operators' dashboards and alerts (deploy/prometheus/fabloc-alerts.yaml)
// read memory and restarts from these names whatever the server, so fabloc exports them as the
// Prometheus client libraries do.
#pragma once

#include <string>

namespace fabloc::server {

// The exposition lines (HELP, TYPE and sample) of every figure that could be read; a figure whose
// /proc file is missing or unreadable (not Linux, a sandbox) is left out.
std::string ProcessMetricsText();

}  // namespace fabloc::server
