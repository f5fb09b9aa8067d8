// `fabloc eval`: the offline evaluation of the engine (or the kNN baseline) on CSV files.
#include "client/eval_command.h"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "client/track_eval.h"
#include "core/csv_dataset.h"
#include "core/evaluation.h"
#include "core/knn.h"
#include "core/site_model.h"

namespace fabloc::cli {
namespace {

struct EvalArgs {
  std::string train_path, test_path;
  std::string method = "fabmap", answer = "posterior", engine = "fast", tune = "fast";
  double bin_width = 5.0;
  double pzge = 0.0, pzgne = 0.0;
  uint64_t seed = 1;
  int k = 11;
  bool json = false;
  bool track = false;
};

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

// Draws "stage done/total" on one stderr line when stderr is a terminal.
class Progress {
 public:
  Progress() : enabled_(::isatty(STDERR_FILENO) != 0) {}
  void Show(const std::string& stage, size_t done, size_t total) {
    if (!enabled_) return;
    std::fprintf(stderr, "\r%-12s %zu/%zu   ", stage.c_str(), done, total);
    if (done >= total) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_;
};

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const size_t rank = std::min(values.size() - 1, static_cast<size_t>(q * static_cast<double>(values.size())));
  std::nth_element(values.begin(), values.begin() + rank, values.end());
  return values[rank];
}

// The answer for a test scan the method refuses (kNN: no known BSSID): the centroid of the most
// common building and floor of the training data, what a client would do without a fix. Scoring
// such scans at (0, 0) would add kilometres of UTM offset to every position metric.
Location FallbackLocation(const std::vector<LabelledScan>& train) {
  std::map<std::pair<int32_t, int32_t>, std::pair<size_t, Location>> floors;
  for (const LabelledScan& s : train) {
    auto& [count, sum] = floors[{s.location.building, s.location.floor}];
    ++count;
    sum.x += s.location.x;
    sum.y += s.location.y;
  }
  Location best;
  size_t best_count = 0;
  for (const auto& [key, entry] : floors) {
    if (entry.first <= best_count) continue;
    best_count = entry.first;
    best = Location{key.first, key.second, entry.second.x / entry.first, entry.second.y / entry.first};
  }
  return best;
}

int RunEval(const EvalArgs& args) {
  Progress progress;
  auto train = LoadUjiCsvFile(args.train_path);
  if (!train.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", train.status().message().c_str()), 1;
  auto test = LoadUjiCsvFile(args.test_path);
  if (!test.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", test.status().message().c_str()), 1;

  std::function<StatusOr<Location>(const LabelledScan&)> localize;
  std::shared_ptr<const SiteModel> model;
  std::unique_ptr<KnnLocalizer> knn;
  uint32_t places = 0, features = 0;
  double pzge = 0.0, pzgne = 0.0;
  const auto train_start = Clock::now();
  if (args.method == "knn") {
    KnnOptions options;
    options.k = args.k;
    auto built = KnnLocalizer::Build(*train, options);
    if (!built.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", built.status().message().c_str()), 1;
    knn = std::move(built).value();
    places = static_cast<uint32_t>(train->size());
    localize = [&](const LabelledScan& s) -> StatusOr<Location> {
      auto answer = knn->Localize(s.readings);
      if (!answer.ok()) return answer.status();
      return answer->location;
    };
  } else {
    TrainOptions options;
    options.bins.width_dbm = args.bin_width;
    options.split.seed = args.seed;
    options.tune = args.tune == "grid" ? TuneMode::kGrid : TuneMode::kFast;
    options.tune_answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    if (args.pzge > 0.0 || args.pzgne > 0.0) options.detector = DetectorParams{args.pzge, args.pzgne};
    options.progress = [&](const std::string& stage, size_t done, size_t total) { progress.Show(stage, done, total); };
    auto trained = SiteModel::Train(*train, options);
    if (!trained.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", trained.status().message().c_str()), 1;
    model = std::move(trained).value();
    places = model->info().places;
    features = model->info().features;
    pzge = model->info().detector.pzge;
    pzgne = model->info().detector.pzgne;
    LocalizeOptions lo;
    lo.answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    lo.engine = args.engine == "reference" ? EngineKind::kReference : EngineKind::kFast;
    localize = [&, lo](const LabelledScan& s) -> StatusOr<Location> {
      auto answer = model->Localize(s.readings, lo);
      if (!answer.ok()) return answer.status();
      return answer->location;
    };
  }
  const double train_seconds = Seconds(train_start);

  const Location fallback = FallbackLocation(*train);
  MetricsAccumulator metrics;
  std::vector<double> latency_ms;
  latency_ms.reserve(test->size());
  size_t failed = 0;
  for (size_t i = 0; i < test->size(); ++i) {
    const auto start = Clock::now();
    auto answer = localize((*test)[i]);
    latency_ms.push_back(Seconds(start) * 1e3);
    if (answer.ok()) {
      metrics.Add((*test)[i].location, *answer);
    } else {
      ++failed;
      metrics.Add((*test)[i].location, fallback);
    }
    if (i % 64 == 0 || i + 1 == test->size()) progress.Show("localizing", i + 1, test->size());
  }
  EvalMetrics m = metrics.Finish();
  nlohmann::json tracking = nlohmann::json::object();
  if (args.track) {
    LocalizeOptions lo;
    lo.answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    auto tracked = EvaluateTracks(*model, *test, lo, fallback);
    if (!tracked.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", tracked.status().message().c_str()), 1;
    m = tracked->tracked;
    tracking = {{"tracks", tracked->tracks},
                {"track_resets", tracked->resets},
                {"max_track_token_chars", tracked->max_token_chars},
                {"single_scan_mean_error_m", tracked->single.mean_error_m},
                {"single_scan_score", tracked->single.score}};
  }
  nlohmann::json out = {
      {"method", args.method},
      {"score", m.score},
      {"e_d_m", m.e_d_m},
      {"building_accuracy", m.building_accuracy},
      {"floor_accuracy", m.floor_accuracy},
      {"mean_error_m", m.mean_error_m},
      {"p75_error_m", m.p75_error_m},
      {"evaal_error_m", m.evaal_error_m},
      {"places", places},
      {"features", features},
      {"train_seconds", train_seconds},
      {"query_ms_p50", Percentile(latency_ms, 0.50)},
      {"query_ms_p99", Percentile(latency_ms, 0.99)},
      {"test_scans", m.scans},
      {"unanswered", failed},
  };
  if (args.method != "knn") {
    out["answer"] = args.answer;
    out["engine"] = args.engine;
    out["pzge"] = pzge;
    out["pzgne"] = pzgne;
    out["bin_width_dbm"] = args.bin_width;
  }
  out.update(tracking);
  if (args.json) {
    std::printf("%s\n", out.dump().c_str());
    return 0;
  }
  std::printf("method            %s\n", args.method.c_str());
  if (args.method != "knn") {
    std::printf("answer / engine   %s / %s\n", args.answer.c_str(), args.engine.c_str());
    std::printf("PzGe / PzGne      %.4f / %.5f\n", pzge, pzgne);
  }
  std::printf("test scans        %zu (%zu refused, scored at the fallback answer)\n", m.scans, failed);
  std::printf("score             %.4f  (building and floor right)\n", m.score);
  std::printf("e_d               %.2f m (mean 2D error of those)\n", m.e_d_m);
  std::printf("building / floor  %.4f / %.4f\n", m.building_accuracy, m.floor_accuracy);
  std::printf("2D error          mean %.2f m, p75 %.2f m\n", m.mean_error_m, m.p75_error_m);
  std::printf("EvAAL error       %.2f m\n", m.evaal_error_m);
  std::printf("places / features %u / %u\n", places, features);
  std::printf("training          %.2f s\n", train_seconds);
  if (args.track) {
    std::printf("tracked           %zu tracks; single scans: mean error %.2f m, score %.4f\n",
                tracking["tracks"].get<size_t>(), tracking["single_scan_mean_error_m"].get<double>(),
                tracking["single_scan_score"].get<double>());
  }
  std::printf("query latency     p50 %.4f ms, p99 %.4f ms\n", Percentile(latency_ms, 0.50), Percentile(latency_ms, 0.99));
  return 0;
}

}  // namespace

void RegisterEvalCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand("eval", "Train on a CSV and evaluate on another (offline, no server)");
  cmd->add_option("--train", args->train_path, "Training CSV (UJIIndoorLoc layout, plain or gzip)")->required();
  cmd->add_option("--test", args->test_path, "Test CSV (same layout)")->required();
  cmd->add_option("--method", args->method, "fabmap or knn")->check(CLI::IsMember({"fabmap", "knn"}));
  cmd->add_option("--bin-width", args->bin_width, "Thermometer bin width in dBm")->check(CLI::Range(0.5, 50.0));
  cmd->add_option("--pzge", args->pzge, "Fixed PzGe (with --pzgne; otherwise tuned)");
  cmd->add_option("--pzgne", args->pzgne, "Fixed PzGne (with --pzge; otherwise tuned)");
  cmd->add_option("--answer", args->answer, "top1 or posterior")->check(CLI::IsMember({"top1", "posterior"}));
  cmd->add_option("--engine", args->engine, "fast or reference")->check(CLI::IsMember({"fast", "reference"}));
  cmd->add_option("--tune", args->tune, "fast (coarse-to-fine) or grid (the paper's full grid)")
      ->check(CLI::IsMember({"fast", "grid"}));
  cmd->add_option("--seed", args->seed, "Seed of the training draws");
  cmd->add_option("--k", args->k, "Neighbours for --method knn")->check(CLI::Range(1, 100));
  cmd->add_flag("--json", args->json, "Print the metrics as one JSON object");
  cmd->add_flag("--track", args->track,
                "Score the test scans as tracks (by phone, user, time; new track after 120 s) through track tokens");
  cmd->callback([args, &exit_code] {
    if ((args->pzge > 0.0) != (args->pzgne > 0.0)) {
      std::fprintf(stderr, "fabloc eval: --pzge and --pzgne go together\n");
      exit_code = 2;
      return;
    }
    if (args->track && args->method == "knn") {
      std::fprintf(stderr, "fabloc eval: --track needs --method fabmap\n");
      exit_code = 2;
      return;
    }
    exit_code = RunEval(*args);
  });
}

}  // namespace fabloc::cli
