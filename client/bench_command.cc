// `fabloc bench --site S [--connections N] [--in-flight M] [--duration SEC | --requests N]
// [--rate R] [--scans FILE] [--call localize|health|batch [--batch-size B]]`: drives Localize
// (or Health/Check, or LocalizeBatch) with scans from a CSV, in a closed loop or at a fixed rate
// (open loop), and prints the figures.
#include "client/bench_command.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "client/load_generator.h"
#include "client/proto_convert.h"
#include "core/csv_dataset.h"

namespace fabloc::cli {

namespace {

struct BenchFlags {
  std::string site;
  int connections = 4;
  int in_flight = 0;
  double duration_seconds = 10;
  uint64_t requests = 0;
  double warmup_seconds = 0.5;
  std::string scans_file;
  size_t scan_count = 1000;
  int top_k = 0;
  std::string call = "localize";
  double rate = 0;
  int batch_size = 100;
};

// The bundled UJIIndoorLoc training file: $FABLOC_DATA, the source tree it was built from, or
// share/fabloc beside the installed binary.
std::string DefaultScansFile() {
  if (const char* env = std::getenv("FABLOC_DATA"); env != nullptr && *env != '\0') return env;
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  const fs::path candidates[] = {
      FABLOC_BUNDLED_DATA,
      exe.parent_path().parent_path() / "share/fabloc/ujiindoorloc-training.csv.gz",
  };
  for (const fs::path& candidate : candidates) {
    if (fs::exists(candidate, error)) return candidate.string();
  }
  return FABLOC_BUNDLED_DATA;
}

void PrintHuman(const LoadResult& result, const client::Client& probe, const std::string& site) {
  const LatencySummary& l = result.latency;
  std::printf("bench %s %s site %s: %d connections, %d in flight, %.2f s measured\n",
              client::ProtocolName(probe.protocol()), probe.address().c_str(), site.c_str(),
              result.connections, result.in_flight, result.seconds);
  std::printf("requests    %llu ok, %llu failed\n", static_cast<unsigned long long>(l.ok),
              static_cast<unsigned long long>(l.errors));
  std::printf("throughput  %.0f requests/s", result.requests_per_second);
  if (result.scans_per_second != result.requests_per_second) {
    std::printf(", %.0f scans/s", result.scans_per_second);
  }
  if (result.offered_rate > 0) std::printf(" (open loop at %.0f requests/s)", result.offered_rate);
  std::printf("\n");
  std::printf("latency ms  mean %.3f  p50 %.3f  p90 %.3f  p99 %.3f  p99.9 %.3f  max %.3f\n",
              l.mean_ms, l.p50_ms, l.p90_ms, l.p99_ms, l.p999_ms, l.max_ms);
  for (const auto& [code, count] : l.errors_by_code) {
    std::printf("errors      %s: %llu\n", code.c_str(), static_cast<unsigned long long>(count));
  }
  if (!l.first_error.empty()) std::printf("first error %s\n", l.first_error.c_str());
}

nlohmann::json ToJsonObject(const LoadResult& result, const client::Client& probe,
                            const std::string& site) {
  const LatencySummary& l = result.latency;
  nlohmann::json errors = nlohmann::json::object();
  for (const auto& [code, count] : l.errors_by_code) errors[code] = count;
  return {
      {"protocol", client::ProtocolName(probe.protocol())},
      {"address", probe.address()},
      {"site", site},
      {"connections", result.connections},
      {"in_flight", result.in_flight},
      {"seconds", result.seconds},
      {"requests_ok", l.ok},
      {"requests_failed", l.errors},
      {"requests_per_second", result.requests_per_second},
      {"scans_per_second", result.scans_per_second},
      {"offered_rate", result.offered_rate},
      {"latency_ms",
       {{"mean", l.mean_ms}, {"p50", l.p50_ms}, {"p90", l.p90_ms}, {"p99", l.p99_ms},
        {"p999", l.p999_ms}, {"max", l.max_ms}}},
      {"errors_by_code", errors},
      {"first_error", l.first_error},
  };
}

int Run(const GlobalOptions& global, const BenchFlags& flags) {
  StatusOr<Endpoint> endpoint = ResolveEndpoint(global);
  if (!endpoint.ok()) return UsageError(endpoint.status().message());
  const std::string file = flags.scans_file.empty() ? DefaultScansFile() : flags.scans_file;
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(file);
  if (!scans.ok()) {
    std::cerr << "fabloc: " << scans.status().ToString() << "\n";
    return kExitUsage;
  }

  LoadOptions load;
  load.protocol = endpoint->protocol;
  load.client = endpoint->options;
  load.connections = flags.connections;
  load.in_flight = flags.in_flight;
  load.duration = std::chrono::milliseconds(static_cast<int64_t>(flags.duration_seconds * 1000));
  load.warmup = std::chrono::milliseconds(static_cast<int64_t>(flags.warmup_seconds * 1000));
  load.max_requests = flags.requests;
  load.call = flags.call == "health"  ? LoadCall::kHealthCheck
              : flags.call == "batch" ? LoadCall::kLocalizeBatch
                                      : LoadCall::kLocalize;
  load.rate = flags.rate;
  load.batch_size = flags.batch_size;
  // A scan that heard nothing is a request the server must refuse: not load to measure.
  std::erase_if(*scans, [](const LabelledScan& scan) { return scan.readings.empty(); });
  if (scans->empty()) return UsageError("scan file " + file + " holds no scan with a reading");
  // Spread the chosen scans evenly over the file (it is ordered by building and floor).
  const size_t count = std::min(flags.scan_count, scans->size());
  for (size_t i = 0; i < count; ++i) {
    const LabelledScan& scan = (*scans)[i * scans->size() / count];
    fabloc::v1::LocalizeRequest& request = load.requests.emplace_back();
    request.set_site(flags.site);
    request.set_top_k(flags.top_k);
    for (const Reading& reading : scan.readings) client::ToProto(reading, request.add_readings());
  }

  // One call first: an unknown site or a server that is down fails here with a clear exit code.
  std::unique_ptr<client::Client> probe;
  if (int code = Connect(global, &probe); code != kExitOk) return code;
  if (StatusOr<fabloc::v1::Site> site = probe->GetSite(flags.site); !site.ok()) {
    return Fail(site.status());
  }
  if (isatty(STDERR_FILENO) && !global.json) {
    std::fprintf(stderr, "running %s...\n",
                 flags.requests > 0 ? (std::to_string(flags.requests) + " requests").c_str()
                                    : (std::to_string(flags.duration_seconds) + " s").c_str());
  }
  StatusOr<LoadResult> result = RunLoad(load);
  if (!result.ok()) return UsageError(result.status().message());
  if (global.json) {
    std::cout << ToJsonObject(*result, *probe, flags.site).dump(2) << "\n";
  } else {
    PrintHuman(*result, *probe, flags.site);
  }
  if (result->latency.errors == 0) return kExitOk;
  return kExitFailure;
}

}  // namespace

void RegisterBenchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  auto flags = std::make_shared<BenchFlags>();
  CLI::App* command = app.add_subcommand(
      "bench",
      "Localize load over gRPC or HTTP, closed loop or at a fixed rate: requests/s and latency "
      "percentiles");
  command->add_option("--site", flags->site, "Site to localize in")->required();
  command->add_option("--connections,-c", flags->connections,
                      "Connections (gRPC channels, or HTTP threads with one connection each)")
      ->check(CLI::Range(1, 1024));
  command->add_option("--in-flight", flags->in_flight,
                      "gRPC calls in flight in all (default 8 per connection; with --rate, the "
                      "most outstanding, default 10000)")
      ->check(CLI::Range(0, 65536));
  command->add_option("--duration,-d", flags->duration_seconds, "Seconds to measure")
      ->check(CLI::PositiveNumber);
  command->add_option("--requests,-n", flags->requests,
                      "Stop after this many requests instead of after --duration");
  command->add_option("--warmup", flags->warmup_seconds, "Seconds of warm-up not counted")
      ->check(CLI::NonNegativeNumber);
  command->add_option("--scans", flags->scans_file,
                      "UJIIndoorLoc CSV whose scans are sent (default: the bundled training set)");
  command->add_option("--scan-count", flags->scan_count, "Distinct scans to cycle through")
      ->check(CLI::PositiveNumber);
  command->add_option("--top-k", flags->top_k, "top_k of each request")
      ->check(CLI::NonNegativeNumber);
  command->add_option("--call", flags->call,
                      "What to send: localize, health (gRPC Health/Check: the gRPC stack's "
                      "ceiling on this server), or batch (LocalizeBatch of --batch-size scans)")
      ->check(CLI::IsMember({"localize", "health", "batch"}));
  command->add_option("--batch-size", flags->batch_size,
                      "Scans per LocalizeBatch call of --call batch (at most the server's 1000)")
      ->check(CLI::Range(1, 1000));
  command->add_option("--rate", flags->rate,
                      "Open loop: send this many requests per second in all, each timed from "
                      "when it was due (0: closed loop, the next request when an answer arrives)")
      ->check(CLI::NonNegativeNumber);
  command->callback([&global, &exit_code, flags] { exit_code = Run(global, *flags); });
}

}  // namespace fabloc::cli
