// `fabloc localize --site S [--top-k K] [--answer posterior|top1] [--track-file F] BSSID=RSSI ...`,
// or a JSON LocalizeRequest on stdin when no reading is given. With --track-file the scan continues
// the track whose token F holds (a missing or empty F starts one), and the answer's token replaces
// it, so a shell loop follows a walk.
#include "client/localize_command.h"

#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <google/protobuf/util/json_util.h>

#include "core/site_model.h"

namespace fabloc::cli {

namespace {

struct LocalizeFlags {
  std::string site;
  std::vector<std::string> readings;
  int top_k = 0;
  std::string answer;
  std::string track_file;
  int64_t timestamp_ms = 0;  // 0: now, when tracking
};

// The token in `path`, "" when the file does not exist or holds none.
StatusOr<std::string> ReadTrackToken(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    if (errno == ENOENT) return std::string();
    return Status::InvalidArgument("--track-file " + path + ": cannot read it (" + std::strerror(errno) + ")");
  }
  std::string token((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
  return token;
}

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// "aa:bb:cc:dd:ee:ff=-67" -> reading. The BSSID is everything before the last '='.
Status ParseReading(const std::string& text, fabloc::v1::Reading* out) {
  const size_t eq = text.rfind('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) {
    return Status::InvalidArgument("reading '" + text + "': expected BSSID=RSSI, e.g. WAP007=-67");
  }
  const std::string rssi = text.substr(eq + 1);
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(rssi.c_str(), &end);
  if (errno != 0 || end != rssi.c_str() + rssi.size() || !std::isfinite(value)) {
    return Status::InvalidArgument("reading '" + text + "': RSSI '" + rssi +
                                   "' is not a finite number of dBm");
  }
  out->set_bssid(text.substr(0, eq));
  out->set_rssi_dbm(value);
  return Status::Ok();
}

Status BuildRequest(const LocalizeFlags& flags, fabloc::v1::LocalizeRequest* request) {
  if (flags.readings.empty()) {
    if (isatty(STDIN_FILENO)) {
      return Status::InvalidArgument(
          "no readings: give BSSID=RSSI arguments or pipe a JSON LocalizeRequest on stdin");
    }
    std::string text((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
    google::protobuf::util::JsonParseOptions options;
    auto parsed = google::protobuf::util::JsonStringToMessage(text, request, options);
    if (!parsed.ok()) {
      return Status::InvalidArgument("stdin is not a JSON LocalizeRequest: " +
                                     std::string(parsed.message()));
    }
  }
  for (const std::string& text : flags.readings) {
    FABLOC_RETURN_IF_ERROR(ParseReading(text, request->add_readings()));
  }
  if (!flags.site.empty()) request->set_site(flags.site);
  if (request->site().empty()) return Status::InvalidArgument("no site: give --site S");
  if (flags.top_k > 0) request->set_top_k(flags.top_k);
  if (flags.answer == "top1") request->set_answer(fabloc::v1::ANSWER_MODE_TOP1);
  if (flags.answer == "posterior") request->set_answer(fabloc::v1::ANSWER_MODE_POSTERIOR);
  if (flags.timestamp_ms > 0) request->set_timestamp_ms(flags.timestamp_ms);
  if (!flags.track_file.empty()) {
    StatusOr<std::string> token = ReadTrackToken(flags.track_file);
    if (!token.ok()) return token.status();
    request->set_track_token(*token);
    if (request->timestamp_ms() == 0) request->set_timestamp_ms(NowMs());
  }
  return Status::Ok();
}

void PrintLocation(const fabloc::v1::Location& location) {
  std::printf("building %d floor %d at x=%.2f y=%.2f", location.building(), location.floor(),
              location.x(), location.y());
}

void PrintHuman(const fabloc::v1::LocalizeResponse& response) {
  std::printf("site %s (model %s): ", response.site().c_str(), response.model_version().c_str());
  PrintLocation(response.location());
  if (response.accuracy_m() > 0.0) std::printf(", accuracy %.1f m (68 %%)", response.accuracy_m());
  std::printf("\nconfidence %.4f, new-place probability %.4f, %d known readings, %d unknown BSSIDs\n",
              response.confidence(), response.new_place_probability(), response.known_readings(),
              response.unknown_bssids());
  if (response.has_track_reset()) {
    std::printf("track restarted (%s): %s\n",
                fabloc::v1::TrackReset::Reason_Name(response.track_reset().reason()).c_str(),
                response.track_reset().message().c_str());
  }
  int rank = 0;
  for (const fabloc::v1::PlaceMatch& match : response.matches()) {
    std::printf("  %2d. place %u  p=%.4f  log-lik %.2f  ", ++rank, match.place_id(),
                match.probability(), match.log_likelihood());
    PrintLocation(match.location());
    std::printf("\n");
  }
}

int Run(const GlobalOptions& global, const LocalizeFlags& flags) {
  fabloc::v1::LocalizeRequest request;
  Status built = BuildRequest(flags, &request);
  if (!built.ok()) return UsageError(built.message());
  std::unique_ptr<client::Client> client;
  if (int code = Connect(global, &client); code != kExitOk) return code;
  StatusOr<fabloc::v1::LocalizeResponse> response = client->Localize(request);
  if (!response.ok()) return Fail(response.status());
  if (!flags.track_file.empty()) {
    Status saved = WriteFileAtomically(flags.track_file, response->track_token() + "\n");
    if (!saved.ok()) return Fail(saved.WithContext("--track-file"));
  }
  return PrintAnswer(global, *response, PrintHuman);
}

}  // namespace

void RegisterLocalizeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  auto flags = std::make_shared<LocalizeFlags>();
  CLI::App* command = app.add_subcommand(
      "localize", "Locate one scan: BSSID=RSSI arguments, or a JSON LocalizeRequest on stdin");
  command->add_option("--site", flags->site, "Site to localize in (overrides the JSON's site)");
  command->add_option("--top-k", flags->top_k, "Also return the K most probable places")
      ->check(CLI::NonNegativeNumber);
  command->add_option("--answer", flags->answer,
                      "posterior (floor with most mass, averaged position) or top1 (best place)")
      ->check(CLI::IsMember({"posterior", "top1"}));
  command->add_option("--track-file", flags->track_file,
                      "Continue the track whose token this file holds (none: start one); the answer's "
                      "token is written back");
  command->add_option("--timestamp-ms", flags->timestamp_ms,
                      "When the scan was taken (Unix ms); with --track-file the default is now")
      ->check(CLI::NonNegativeNumber);
  command->add_option("readings", flags->readings, "Readings as BSSID=RSSI (dBm)");
  command->callback([&global, &exit_code, flags] { exit_code = Run(global, *flags); });
}

}  // namespace fabloc::cli
