// `fabloc eval`: the offline evaluation of the engine (or the kNN baseline) on CSV files.
#include "client/eval_command.h"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <tuple>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "client/eval_report.h"
#include "client/track_eval.h"
#include "core/answer_quality.h"
#include "core/csv_dataset.h"
#include "core/evaluation.h"
#include "core/knn.h"
#include "core/site_model.h"
#include "core/track_fitting.h"

namespace fabloc::cli {
namespace {

struct EvalArgs {
  std::string train_path, test_path;
  std::string method = "fabmap", answer = "posterior", engine = "fast", tune = "fast";
  double bin_width = 5.0;
  double pzge = 0.0, pzgne = 0.0;
  uint64_t seed = 1;
  int k = 11;
  std::string unmapped_floor;  // --unmapped-floor B:F: train without that floor, report new_place_auc
  bool json = false;
  std::string report_dir;  // --report: write DIR/index.html and DIR/predictions.csv
  std::string compare;     // --compare knn: evaluate the kNN baseline too, beside the method
  bool track = false;      // --track: score the test scans as tracks through track tokens
  // --track-by: what a track is keyed by before time cuts it: "phone-user" (each walker),
  // "phone" (users merged, as a log without user ids) or "time" (every scan one log).
  std::string track_by = "phone-user";
  std::string model_path;  // --model: evaluate this stored model instead of training one
  std::string save_path;   // --save-model: write the trained model here
  bool refit_track = false;  // --refit-track: fit the stored model's tracking filter again on --train
};

// The training time stamped into a model: SOURCE_DATE_EPOCH (seconds) when set, as reproducible
// builds do, so that two runs on the same training file write the same bytes; otherwise now.
StatusOr<std::optional<int64_t>> TrainedAtFromEnvironment() {
  const char* epoch = std::getenv("SOURCE_DATE_EPOCH");
  if (epoch == nullptr || *epoch == '\0') return std::optional<int64_t>();
  char* end = nullptr;
  errno = 0;
  const long long seconds = std::strtoll(epoch, &end, 10);
  if (errno != 0 || *end != '\0' || seconds < 0 || seconds > 253402300799LL) {
    return Status::InvalidArgument(std::string("SOURCE_DATE_EPOCH must be whole seconds since 1970, got '") + epoch +
                                   "'");
  }
  return std::optional<int64_t>(static_cast<int64_t>(seconds) * 1000);
}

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

// One method's run: the --json object, the per-scan answers (kept for --report) and the model.
struct MethodEval {
  nlohmann::json out;
  EvalMetrics metrics;
  std::vector<double> latency_ms;
  std::vector<ScanPrediction> predictions;  // with --track, the tracked answers
  std::optional<MethodRun> single_scan_run;  // --track --report: the same scans answered alone
  std::shared_ptr<const SiteModel> model;
};

// The name of the single-scan run beside a tracked one in --report (the method's name, then this).
constexpr const char* kSingleScanRunSuffix = "-single-scan";

// The metrics --json prints for a set of answers.
nlohmann::json MetricsJson(const EvalMetrics& m) {
  return {{"score", m.score},
          {"e_d_m", m.e_d_m},
          {"building_accuracy", m.building_accuracy},
          {"floor_accuracy", m.floor_accuracy},
          {"mean_error_m", m.mean_error_m},
          {"p75_error_m", m.p75_error_m},
          {"evaal_error_m", m.evaal_error_m},
          {"test_scans", m.scans}};
}

StatusOr<MethodEval> EvaluateMethod(const EvalArgs& args, const std::vector<LabelledScan>* train,
                                    const std::vector<LabelledScan>* test, std::optional<FloorId> unmapped,
                                    Progress& progress) {
  const bool keep_predictions = !args.report_dir.empty();
  std::function<StatusOr<LocalizeResult>(const LabelledScan&)> localize;
  std::shared_ptr<const SiteModel> model;
  std::unique_ptr<KnnLocalizer> knn;
  uint32_t places = 0, features = 0;
  double pzge = 0.0, pzgne = 0.0;
  nlohmann::json track_fit;  // --refit-track: what the fit found on the training file's held-out tracks
  const auto train_start = Clock::now();
  if (args.method == "knn") {
    KnnOptions options;
    options.k = args.k;
    auto built = KnnLocalizer::Build(*train, options);
    if (!built.ok()) return built.status();
    knn = std::move(built).value();
    places = static_cast<uint32_t>(train->size());
    localize = [&](const LabelledScan& s) -> StatusOr<LocalizeResult> {
      auto answer = knn->Localize(s.readings);
      if (!answer.ok()) return answer.status();
      LocalizeResult result;
      result.location = answer->location;
      return result;
    };
  } else {
    TrainOptions options;
    options.bins.width_dbm = args.bin_width;
    options.split.seed = args.seed;
    options.tune = args.tune == "grid" ? TuneMode::kGrid : TuneMode::kFast;
    options.tune_answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    if (args.pzge > 0.0 || args.pzgne > 0.0) options.detector = DetectorParams{args.pzge, args.pzgne};
    options.progress = [&](const std::string& stage, size_t done, size_t total) { progress.Show(stage, done, total); };
    auto trained_at = TrainedAtFromEnvironment();
    if (!trained_at.ok()) return trained_at.status();
    options.trained_at_unix_ms = *trained_at;
    auto trained = args.model_path.empty() ? SiteModel::Train(*train, options) : LoadModelFile(args.model_path);
    if (!trained.ok()) return trained.status();
    model = std::move(trained).value();
    if (args.refit_track) {
      TrackFit fit;
      auto refit = RefitTrackFilter(*model, *train, &fit);
      if (!refit.ok()) return refit.status();
      model = std::move(refit).value();
      track_fit = {{"fitted", fit.fitted},
                   {"enabled", fit.params.enabled},
                   {"smooth", fit.params.smooth},
                   {"mix", fit.params.mix},
                   {"accel_sigma", fit.params.accel_sigma},
                   {"measurement_sigma_m", fit.params.measurement_sigma_m},
                   {"noise_per_radius", fit.params.noise_per_radius},
                   {"single_share", fit.params.single_share},
                   {"heading_weight", fit.params.heading_weight},
                   {"network_share", fit.params.network_share},
                   {"network_gate_m", fit.params.network_gate_m},
                   {"folds", fit.folds},
                   {"worst_fold_ratio", fit.worst_fold_ratio},
                   {"held_out_steps", fit.held_out_steps},
                   {"interleaved_steps", fit.interleaved_steps},
                   {"interleaved_worst_ratio", fit.interleaved_worst_ratio},
                   {"single_scan_mean_error_m", fit.single_mean_error_m},
                   {"single_scan_score", fit.single_score},
                   {"tracked_mean_error_m", fit.tracked_mean_error_m},
                   {"tracked_score", fit.tracked_score},
                   {"tracked_radius_answers", fit.tracked_radius_answers},
                   {"tracked_radius_relative", fit.params.accuracy_relative},
                   {"tracked_radius_left_out_miss", fit.tracked_radius_miss_m},
                   {"tracked_radius_left_out_miss_relative", fit.tracked_radius_miss_relative},
                   {"tracked_radii", fit.params.accuracy.radius_m},
                   {"tracked_radius_spread_edges_m", fit.params.accuracy.key_edges}};
    }
    if (!args.save_path.empty()) {
      Status saved = SaveModelFile(*model, args.save_path);
      if (!saved.ok()) return saved.WithContext("--save-model " + args.save_path);
    }
    places = model->info().places;
    features = model->info().features;
    pzge = model->info().detector.pzge;
    pzgne = model->info().detector.pzgne;
    LocalizeOptions lo;
    lo.answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    lo.engine = args.engine == "reference" ? EngineKind::kReference : EngineKind::kFast;
    localize = [&, lo](const LabelledScan& s) -> StatusOr<LocalizeResult> { return model->Localize(s.readings, lo); };
  }
  const double train_seconds = Seconds(train_start);

  const Location fallback = FallbackLocation(*train);
  MetricsAccumulator metrics;
  AnswerQualityAccumulator quality(unmapped);
  std::vector<double> latency_ms;
  latency_ms.reserve(test->size());
  std::vector<ScanPrediction> predictions;
  if (keep_predictions) predictions.reserve(test->size());
  size_t failed = 0;
  for (size_t i = 0; i < test->size(); ++i) {
    const auto start = Clock::now();
    auto answer = localize((*test)[i]);
    latency_ms.push_back(Seconds(start) * 1e3);
    const Location& truth = (*test)[i].location;
    if (answer.ok()) {
      metrics.Add(truth, answer->location);
      quality.Add(truth, *answer);
    } else {
      ++failed;
      metrics.Add(truth, fallback);
    }
    if (keep_predictions) predictions.push_back(PredictionOf(truth, answer.ok() ? &*answer : nullptr, fallback));
    if (i % 64 == 0 || i + 1 == test->size()) progress.Show("localizing", i + 1, test->size());
  }
  EvalMetrics m = metrics.Finish();
  nlohmann::json tracking = nlohmann::json::object();
  std::optional<double> tracked_coverage, tracked_mean_accuracy;
  std::optional<MethodRun> single_scan_run;
  if (args.track && model) {
    LocalizeOptions lo;
    lo.answer = args.answer == "top1" ? AnswerMode::kTop1 : AnswerMode::kPosterior;
    std::vector<ScanPrediction> tracked_predictions;
    // A coarser key merges walkers into one log: the ids it ignores are cleared in a copy.
    std::vector<LabelledScan> regrouped;
    if (args.track_by != "phone-user") {
      regrouped = *test;
      for (LabelledScan& s : regrouped) {
        s.user_id = 0;
        if (args.track_by == "time") s.phone_id = 0;
      }
    }
    const std::vector<LabelledScan>& as_tracks = regrouped.empty() ? *test : regrouped;
    auto tracked = EvaluateTracks(*model, as_tracks, lo, fallback, keep_predictions ? &tracked_predictions : nullptr);
    if (!tracked.ok()) return tracked.status();
    if (keep_predictions) {
      // The report shows the tracked answers as the method's, as --json scores them, and the same
      // scans answered alone beside them.
      nlohmann::json single_summary = MetricsJson(m);
      single_summary["method"] = args.method + kSingleScanRunSuffix;
      single_summary["query_ms_p50"] = Percentile(latency_ms, 0.50);
      single_summary["query_ms_p99"] = Percentile(latency_ms, 0.99);
      if (quality.accuracy_coverage()) {
        single_summary["accuracy_coverage"] = *quality.accuracy_coverage();
        single_summary["mean_accuracy_m"] = *quality.mean_accuracy_m();
      }
      single_scan_run =
          MethodRun{args.method + kSingleScanRunSuffix, std::move(single_summary), std::move(predictions)};
      predictions = std::move(tracked_predictions);
    }
    m = tracked->tracked;
    // The accuracy figures below are the tracked answers' too.
    tracked_coverage = tracked->accuracy_coverage;
    tracked_mean_accuracy = tracked->mean_accuracy_m;
    tracking = {{"tracks", tracked->tracks},
                {"track_by", args.track_by},
                {"track_resets", tracked->resets},
                {"max_track_token_chars", tracked->max_token_chars},
                {"single_scan_mean_error_m", tracked->single.mean_error_m},
                {"single_scan_score", tracked->single.score},
                {"replayed_mean_error_m", tracked->replayed.mean_error_m},
                {"single_scan_query_ms_p50", Percentile(latency_ms, 0.50)},
                {"single_scan_query_ms_p99", Percentile(latency_ms, 0.99)}};
    // Like the other keys, query_ms_* are then the tracked calls'.
    latency_ms = std::move(tracked->latency_ms);
  }
  nlohmann::json out = MetricsJson(m);
  out.update({
      {"method", args.method},
      {"places", places},
      {"features", features},
      {"train_seconds", train_seconds},
      {"query_ms_p50", Percentile(latency_ms, 0.50)},
      {"query_ms_p99", Percentile(latency_ms, 0.99)},
      {"unanswered", failed},
  });
  if (args.track && model) {
    if (tracked_coverage) {
      out["accuracy_coverage"] = *tracked_coverage;
      out["mean_accuracy_m"] = *tracked_mean_accuracy;
    }
    if (quality.accuracy_coverage()) out["single_scan_accuracy_coverage"] = *quality.accuracy_coverage();
  } else if (quality.accuracy_coverage()) {
    out["accuracy_coverage"] = *quality.accuracy_coverage();
    out["mean_accuracy_m"] = *quality.mean_accuracy_m();
  }
  if (unmapped) {
    out["unmapped_floor"] = args.unmapped_floor;
    if (quality.new_place_auc()) out["new_place_auc"] = *quality.new_place_auc();
  }
  if (args.method != "knn") {
    out["answer"] = args.answer;
    out["engine"] = args.engine;
    out["pzge"] = pzge;
    out["pzgne"] = pzgne;
    out["bin_width_dbm"] = args.bin_width;
  }
  out.update(tracking);
  if (!track_fit.is_null()) out["track_fit"] = track_fit;
  return MethodEval{std::move(out), m, std::move(latency_ms), std::move(predictions), std::move(single_scan_run),
                    std::move(model)};
}

// The distinct locations of the training scans: the kNN baseline's "places".
std::vector<Location> TrainingLocations(const std::vector<LabelledScan>& train) {
  std::set<std::tuple<int32_t, int32_t, double, double>> seen;
  std::vector<Location> out;
  for (const LabelledScan& s : train) {
    if (seen.insert({s.location.building, s.location.floor, s.location.x, s.location.y}).second) {
      out.push_back(s.location);
    }
  }
  return out;
}

Status WriteReport(const EvalArgs& args, const std::vector<LabelledScan>& train, MethodEval& main,
                   MethodEval* compared) {
  const auto start = Clock::now();
  EvalReportInput input;
  input.train_path = args.train_path;
  input.test_path = args.test_path;
  input.runs.push_back({args.method, main.out, std::move(main.predictions)});
  if (main.single_scan_run) input.runs.push_back(std::move(*main.single_scan_run));
  if (compared != nullptr) input.runs.push_back({args.compare, compared->out, std::move(compared->predictions)});
  if (main.model) {
    input.known_places = main.model->place_locations();
    input.tuning_surface = main.model->info().tuning_surface;
    input.chosen = main.model->info().detector;
  } else {
    input.known_places = TrainingLocations(train);
  }
  FABLOC_RETURN_IF_ERROR(WriteEvalReport(args.report_dir, input));
  std::fprintf(stderr, "fabloc eval: report %s/index.html (%.2f s)\n", args.report_dir.c_str(), Seconds(start));
  return Status::Ok();
}

int RunEval(const EvalArgs& args) {
  Progress progress;
  if (!args.report_dir.empty()) {
    Status ready = PrepareReportDir(args.report_dir);
    if (!ready.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", ready.message().c_str()), 1;
  }
  auto train = LoadUjiCsvFile(args.train_path);
  if (!train.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", train.status().message().c_str()), 1;
  auto test = LoadUjiCsvFile(args.test_path);
  if (!test.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", test.status().message().c_str()), 1;
  std::optional<FloorId> unmapped;
  if (!args.unmapped_floor.empty()) {
    auto floor = ParseFloorId(args.unmapped_floor);
    if (!floor.ok()) return std::fprintf(stderr, "fabloc eval: --unmapped-floor: %s\n", floor.status().message().c_str()), 2;
    unmapped = *floor;
    *train = WithoutFloor(*train, *unmapped);
    if (train->empty()) return std::fprintf(stderr, "fabloc eval: --unmapped-floor %s leaves no training scan\n", args.unmapped_floor.c_str()), 2;
  }
  StatusOr<MethodEval> run = EvaluateMethod(args, &*train, &*test, unmapped, progress);
  if (!run.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", run.status().message().c_str()), 1;
  std::optional<MethodEval> compared;
  if (!args.compare.empty()) {
    EvalArgs other = args;
    other.method = args.compare;
    StatusOr<MethodEval> second = EvaluateMethod(other, &*train, &*test, unmapped, progress);
    if (!second.ok()) return std::fprintf(stderr, "fabloc eval: --compare %s: %s\n", args.compare.c_str(),
                                          second.status().message().c_str()), 1;
    compared = std::move(second).value();
  }
  if (!args.report_dir.empty()) {
    Status written = WriteReport(args, *train, *run, compared ? &*compared : nullptr);
    if (!written.ok()) return std::fprintf(stderr, "fabloc eval: %s\n", written.message().c_str()), 1;
  }
  if (compared) run->out["compare"] = {{args.compare, compared->out}};
  const nlohmann::json& out = run->out;
  const EvalMetrics& m = run->metrics;
  const std::vector<double>& latency_ms = run->latency_ms;
  if (args.json) {
    std::printf("%s\n", out.dump().c_str());
    return 0;
  }
  const uint32_t places = out["places"], features = out["features"];
  const size_t failed = out["unanswered"];
  const double train_seconds = out["train_seconds"];
  const double pzge = out.value("pzge", 0.0), pzgne = out.value("pzgne", 0.0);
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
  if (out.contains("tracks")) {
    std::printf("tracked           %zu tracks; single scans: mean error %.2f m, score %.4f, query p50 %.4f ms\n",
                out["tracks"].get<size_t>(), out["single_scan_mean_error_m"].get<double>(),
                out["single_scan_score"].get<double>(), out["single_scan_query_ms_p50"].get<double>());
    std::printf("replayed          mean error %.2f m (the tracks replayed as logs: later scans revise earlier ones)\n",
                out["replayed_mean_error_m"].get<double>());
  }
  std::printf("query latency     p50 %.4f ms, p99 %.4f ms\n", Percentile(latency_ms, 0.50), Percentile(latency_ms, 0.99));
  if (out.contains("accuracy_coverage")) {
    std::printf("accuracy_m        covers %.3f of the scans (mean radius %.2f m; target 0.68)\n",
                out["accuracy_coverage"].get<double>(), out["mean_accuracy_m"].get<double>());
  }
  if (out.contains("new_place_auc")) {
    std::printf("new-place AUC     %.3f (floor %s left out of training)\n", out["new_place_auc"].get<double>(),
                args.unmapped_floor.c_str());
  }
  if (compared) {
    const EvalMetrics& c = compared->metrics;
    std::printf("compared: %-7s score %.4f, e_d %.2f m, building / floor %.4f / %.4f, mean %.2f m, p75 %.2f m\n",
                args.compare.c_str(), c.score, c.e_d_m, c.building_accuracy, c.floor_accuracy, c.mean_error_m,
                c.p75_error_m);
  }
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
  cmd->add_option("--unmapped-floor", args->unmapped_floor,
                  "BUILDING:FLOOR: train without that floor's scans and report new_place_auc, how well "
                  "new_place_probability tells its test scans from the rest");
  cmd->add_flag("--json", args->json, "Print the metrics as one JSON object");
  cmd->add_option("--report", args->report_dir,
                  "Also write DIR/index.html (a self-contained report) and DIR/predictions.csv");
  cmd->add_option("--compare", args->compare, "Also evaluate this method beside --method (knn)")
      ->check(CLI::IsMember({"knn"}));
  cmd->add_flag("--track", args->track,
                "Score the test scans as tracks (by phone, user, time; new track after 120 s) through track tokens");
  CLI::Option* track_by = cmd->add_option("--track-by", args->track_by,
                  "With --track: key tracks by phone-user (each walker; default), phone (users merged, as a "
                  "log without user ids), or time (every scan one log, a stress for the filter's restarts)")
      ->check(CLI::IsMember({"phone-user", "phone", "time"}));
  cmd->add_option("--model", args->model_path,
                  "Evaluate this stored model file instead of training one (--train then only gives the "
                  "answer scored for refused scans and the report's training places)");
  cmd->add_option("--save-model", args->save_path, "Also write the trained model to this file (reusable with --model; stamped "
                  "SOURCE_DATE_EPOCH when set)");
  cmd->add_flag("--refit-track", args->refit_track,
                "With --model: fit its tracking filter again on --train (its own training file), as training "
                "would, without tuning the rest again");
  cmd->callback([args, track_by, &exit_code] {
    if (args->refit_track && args->model_path.empty()) {
      std::fprintf(stderr, "fabloc eval: --refit-track needs --model\n");
      exit_code = 2;
      return;
    }
    if (args->method == "knn" && !(args->model_path.empty() && args->save_path.empty())) {
      std::fprintf(stderr, "fabloc eval: --model and --save-model need --method fabmap\n");
      exit_code = 2;
      return;
    }
    if (!args->model_path.empty() && (args->pzge > 0.0 || args->pzgne > 0.0)) {
      std::fprintf(stderr, "fabloc eval: --model takes the stored detector; leave out --pzge and --pzgne\n");
      exit_code = 2;
      return;
    }
    if ((args->pzge > 0.0) != (args->pzgne > 0.0)) {
      std::fprintf(stderr, "fabloc eval: --pzge and --pzgne go together\n");
      exit_code = 2;
      return;
    }
    if (track_by->count() > 0 && !args->track) {
      std::fprintf(stderr, "fabloc eval: --track-by needs --track\n");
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
