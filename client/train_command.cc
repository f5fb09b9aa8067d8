// `fabloc train --site S FILE.csv[.gz] [--pzge P --pzgne Q] [--tune] [bin options]`: loads the
// file with the core CSV reader and trains the site on the server.
#include "client/train_command.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "client/progress_bar.h"
#include "core/csv_dataset.h"

namespace fabloc::cli {

namespace {

struct TrainFlags {
  std::string site;
  std::string file;
  double pzge = 0;
  double pzgne = 0;
  bool tune = false;
  bool full_grid = false;
  double bin_width = 0;
  double bin_lower = 0;
  int bin_count = 0;
  int places_per_cluster = 0;
  uint64_t seed = 0;
  size_t batch_size = 500;
  size_t limit = 0;
  bool quiet = false;
};

void PrintHuman(const fabloc::v1::TrainResponse& response) {
  const fabloc::v1::Site& site = response.site();
  std::printf("trained site %s: model %s, %u places, %u access points, %u features\n",
              site.name().c_str(), site.model_version().c_str(), site.places(),
              site.access_points(), site.features());
  std::printf("from %u scans in %.1f s (pzge %.4g, pzgne %.4g, bins %.4g dBm wide)\n",
              response.scans(), response.train_seconds(), site.pzge(), site.pzgne(),
              site.bin_width_dbm());
}

int Run(const GlobalOptions& global, const TrainFlags& flags) {
  if ((flags.pzge == 0) != (flags.pzgne == 0)) {
    return UsageError("give both --pzge and --pzgne, or neither (to tune them)");
  }
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(flags.file);
  if (!scans.ok()) {
    std::cerr << "fabloc: " << scans.status().ToString() << "\n";
    return kExitUsage;
  }
  if (flags.limit > 0 && scans->size() > flags.limit) scans->resize(flags.limit);

  std::unique_ptr<client::Client> client;
  if (int code = Connect(global, &client); code != kExitOk) return code;

  client::TrainCall call;
  call.site = flags.site;
  call.batch_size = flags.batch_size;
  fabloc::v1::TrainOptions& options = call.options;
  options.set_pzge(flags.pzge);
  options.set_pzgne(flags.pzgne);
  options.set_tune(flags.tune);
  options.set_full_grid(flags.full_grid);
  options.set_bin_width_dbm(flags.bin_width);
  options.set_bin_lower_dbm(flags.bin_lower);
  options.set_bin_count(flags.bin_count);
  options.set_places_per_cluster(flags.places_per_cluster);
  options.set_seed(flags.seed);

  const bool terminal = !flags.quiet && isatty(STDERR_FILENO) == 1;
  ProgressBar bar("uploading", "scans", terminal);
  if (terminal) {
    std::fprintf(stderr, "training %s on %s (%s) with %zu scans from %s\n", flags.site.c_str(),
                 client->address().c_str(), client::ProtocolName(client->protocol()),
                 scans->size(), flags.file.c_str());
  }
  // The bar ends once the upload is done; the server then trains before it answers.
  call.progress = [&bar, terminal](size_t sent, size_t total) {
    bar.Update(sent, total);
    if (sent == total && terminal && total > 0) {
      bar.Finish();
      std::fprintf(stderr, "waiting for the server to train...\n");
    }
  };
  StatusOr<fabloc::v1::TrainResponse> response = client->Train(call, *scans);
  bar.Finish();
  if (!response.ok()) return Fail(response.status());
  return PrintAnswer(global, *response, PrintHuman);
}

}  // namespace

void RegisterTrainCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  auto flags = std::make_shared<TrainFlags>();
  CLI::App* command = app.add_subcommand(
      "train", "Train (or retrain) a site on the server from a UJIIndoorLoc CSV file");
  command->add_option("--site", flags->site, "Site to train")->required();
  command->add_option("file", flags->file, "UJIIndoorLoc-layout CSV, plain or gzip")->required();
  command->add_option("--pzge", flags->pzge, "Fixed detector p(z=1|e=1) (with --pzgne; else tuned)")
      ->check(CLI::Range(0.0, 1.0));
  command->add_option("--pzgne", flags->pzgne, "Fixed detector p(z=1|e=0)")
      ->check(CLI::Range(0.0, 1.0));
  command->add_flag("--tune", flags->tune, "Tune PzGe/PzGne even when given");
  command->add_flag("--full-grid", flags->full_grid, "Tune on the paper's full grid");
  command->add_option("--bin-width", flags->bin_width, "Thermometer bin width in dBm (default 5)");
  command->add_option("--bin-lower", flags->bin_lower, "Lowest bin edge in dBm (default -110)");
  command->add_option("--bin-count", flags->bin_count, "Number of bins (default: derived)");
  command->add_option("--places-per-cluster", flags->places_per_cluster,
                      "Places per location cluster (default 10)");
  command->add_option("--seed", flags->seed, "Random seed (default 1)");
  command->add_option("--batch-size", flags->batch_size, "Scans per streamed message")
      ->check(CLI::PositiveNumber);
  command->add_option("--limit", flags->limit, "Use only the first N scans of the file");
  command->add_flag("--quiet,-q", flags->quiet, "No progress bar");
  command->callback([&global, &exit_code, flags] { exit_code = Run(global, *flags); });
}

}  // namespace fabloc::cli
