// The `fabloc` command line as a script sees it: the real binary (FABLOC_CLI_BIN) against a real
// fabloc-server on loopback. Trains a small UJIIndoorLoc site, localizes over both protocols,
// lists, shows and deletes sites, runs a short bench, and checks the documented exit codes
// (0 ok, 1 refused, 2 usage, 3 not found, 4 unavailable).
#include <algorithm>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/testing/api_keys.h"
#include "tests/testing/loopback_ports.h"
#include "tests/testing/run_command.h"
#include "tests/testing/server_process.h"
#include "tests/testing/throwaway_tls.h"
#include "tests/testing/uji_subset.h"

namespace fabloc {
namespace {

using testing::CommandResult;
using testing::RunCommand;
using testing::ServerProcess;

constexpr size_t kRows = 300;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    csv_ = work_.path() + "/tiny.csv";
    ASSERT_TRUE(testing::WriteUjiSubset(csv_, kRows));
    server_ = ServerProcess::Start({});
    ASSERT_NE(server_, nullptr);
  }

  // `fabloc <args...>`.
  static CommandResult Fabloc(std::vector<std::string> args, const std::string& stdin_text = "") {
    args.insert(args.begin(), FABLOC_CLI_BIN);
    return RunCommand(args, stdin_text);
  }

  std::string HttpAddress() const { return "127.0.0.1:" + std::to_string(server_->http_port()); }

  // Trains `site` from the test CSV over `protocol_flag` (--grpc or --http); returns the answer.
  nlohmann::json Train(const std::string& site, const std::string& protocol_flag) {
    const std::string address =
        protocol_flag == "--grpc" ? server_->grpc_target() : HttpAddress();
    CommandResult r = Fabloc({"train", protocol_flag, address, "--site", site, csv_, "--pzge",
                              std::to_string(testing::kTestPzge), "--pzgne",
                              std::to_string(testing::kTestPzgne), "--json"});
    EXPECT_EQ(r.exit_code, 0) << r;
    return nlohmann::json::parse(r.out, nullptr, false);
  }

  // The scan's readings as BSSID=RSSI arguments.
  static std::vector<std::string> ReadingArgs(const LabelledScan& scan) {
    std::vector<std::string> args;
    for (const Reading& reading : scan.readings) {
      args.push_back(reading.bssid + "=" + std::to_string(static_cast<int>(reading.rssi_dbm)));
    }
    return args;
  }

  testing::ScopedTempDir work_{"fabloc-cli-test"};
  std::string csv_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(CliTest, TrainsOverGrpcAndLocalizesTheSameOverBothProtocols) {
  const nlohmann::json trained = Train("tiny", "--grpc");
  ASSERT_TRUE(trained.is_object());
  EXPECT_EQ(trained["site"]["name"], "tiny");
  EXPECT_EQ(trained["scans"], kRows);
  EXPECT_GT(trained["site"]["places"].get<int>(), 0);
  const std::string version = trained["site"]["modelVersion"];
  ASSERT_FALSE(version.empty());

  const std::vector<LabelledScan> scans = testing::ReadScans(csv_);
  ASSERT_EQ(scans.size(), kRows);
  const LabelledScan& scan = scans[0];
  ASSERT_FALSE(scan.readings.empty());

  std::vector<std::string> args = {"localize", "--http", HttpAddress(), "--site", "tiny",
                                   "--top-k", "3", "--json"};
  for (const std::string& reading : ReadingArgs(scan)) args.push_back(reading);
  CommandResult over_http = Fabloc(args);
  ASSERT_EQ(over_http.exit_code, 0) << over_http;
  const nlohmann::json http_answer = nlohmann::json::parse(over_http.out, nullptr, false);
  ASSERT_TRUE(http_answer.is_object()) << over_http.out;
  EXPECT_EQ(http_answer["site"], "tiny");
  EXPECT_EQ(http_answer["modelVersion"], version);
  EXPECT_EQ(http_answer["location"]["building"], scan.location.building);
  EXPECT_EQ(http_answer["matches"].size(), 3u);
  EXPECT_EQ(http_answer["knownReadings"], static_cast<int>(scan.readings.size()));

  // The same scan as a JSON LocalizeRequest on stdin, over gRPC: the same answer.
  nlohmann::json request = {{"site", "tiny"}, {"topK", 3}, {"readings", nlohmann::json::array()}};
  for (const Reading& reading : scan.readings) {
    request["readings"].push_back(
        {{"bssid", reading.bssid}, {"rssiDbm", static_cast<int>(reading.rssi_dbm)}});
  }
  CommandResult over_grpc =
      Fabloc({"localize", "--grpc", server_->grpc_target(), "--json"}, request.dump());
  ASSERT_EQ(over_grpc.exit_code, 0) << over_grpc;
  const nlohmann::json grpc_answer = nlohmann::json::parse(over_grpc.out, nullptr, false);
  EXPECT_EQ(grpc_answer, http_answer);

  // Human output names the site, the model and the place.
  std::vector<std::string> human = {"localize", "--grpc", server_->grpc_target(), "--site", "tiny"};
  for (const std::string& reading : ReadingArgs(scan)) human.push_back(reading);
  CommandResult text = Fabloc(human);
  ASSERT_EQ(text.exit_code, 0) << text;
  EXPECT_NE(text.out.find("site tiny (model " + version + ")"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("building " + std::to_string(scan.location.building)), std::string::npos)
      << text.out;
}

// The whole text of `path`, "" when it cannot be read.
std::string FileText(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST_F(CliTest, TrackFileCarriesTheTokenFromOneScanToTheNext) {
  ASSERT_TRUE(Train("tiny", "--grpc").is_object());
  const std::vector<LabelledScan> scans = testing::ReadScans(csv_);
  ASSERT_GE(scans.size(), 3u);
  const std::string track_file = work_.path() + "/walk.token";
  constexpr int64_t kStartMs = 1'765'000'000'000;
  auto localize = [&](const LabelledScan& scan, int64_t timestamp_ms, const std::string& protocol_flag,
                      bool json = true) {
    const std::string address = protocol_flag == "--grpc" ? server_->grpc_target() : HttpAddress();
    std::vector<std::string> args = {"localize", protocol_flag, address, "--site", "tiny", "--track-file", track_file,
                                     "--timestamp-ms", std::to_string(timestamp_ms)};
    if (json) args.push_back("--json");
    for (const std::string& reading : ReadingArgs(scan)) args.push_back(reading);
    return Fabloc(args);
  };

  // No file yet: a new track; the file then holds the answer's token.
  CommandResult first = localize(scans[0], kStartMs, "--grpc");
  ASSERT_EQ(first.exit_code, 0) << first;
  const nlohmann::json first_answer = nlohmann::json::parse(first.out, nullptr, false);
  ASSERT_TRUE(first_answer.is_object()) << first.out;
  EXPECT_FALSE(first_answer.contains("trackReset")) << first.out;
  const std::string first_token = first_answer.value("trackToken", "");
  ASSERT_FALSE(first_token.empty()) << first.out;
  EXPECT_EQ(FileText(track_file), first_token + "\n");

  // The next scan, over the other protocol, continues that track: no reset, and a new token.
  CommandResult second = localize(scans[1], kStartMs + 5000, "--http");
  ASSERT_EQ(second.exit_code, 0) << second;
  const nlohmann::json second_answer = nlohmann::json::parse(second.out, nullptr, false);
  EXPECT_FALSE(second_answer.contains("trackReset")) << second.out;
  const std::string second_token = second_answer.value("trackToken", "");
  ASSERT_FALSE(second_token.empty());
  EXPECT_NE(second_token, first_token);
  EXPECT_EQ(FileText(track_file), second_token + "\n");

  // A clock going backwards: the file's token was sent, so the server says the track restarted.
  CommandResult backwards = localize(scans[2], kStartMs, "--grpc", /*json=*/false);
  ASSERT_EQ(backwards.exit_code, 0) << backwards;
  EXPECT_NE(backwards.out.find("track restarted (TIME_WENT_BACKWARDS)"), std::string::npos) << backwards.out;
  const std::string restarted_token = FileText(track_file);
  EXPECT_NE(restarted_token, second_token + "\n");

  // An altered token is refused (exit 1, naming track_token) and the file is left as it was.
  std::string altered = restarted_token;
  altered[altered.size() / 2] = altered[altered.size() / 2] == 'A' ? 'B' : 'A';
  {
    std::ofstream out(track_file, std::ios::trunc);
    out << altered;
  }
  CommandResult refused = localize(scans[0], kStartMs + 10000, "--http");
  EXPECT_EQ(refused.exit_code, 1) << refused;
  EXPECT_NE(refused.err.find("track_token"), std::string::npos) << refused;
  EXPECT_EQ(FileText(track_file), altered);

  // An empty file starts a track again.
  {
    std::ofstream out(track_file, std::ios::trunc);
  }
  CommandResult fresh = localize(scans[0], kStartMs + 20000, "--grpc");
  ASSERT_EQ(fresh.exit_code, 0) << fresh;
  EXPECT_FALSE(nlohmann::json::parse(fresh.out, nullptr, false).contains("trackReset")) << fresh.out;
  EXPECT_FALSE(FileText(track_file).empty());
}

TEST_F(CliTest, ListsShowsAndDeletesSites) {
  Train("alpha", "--grpc");
  const nlohmann::json beta = Train("beta", "--http");  // CSV loaded by the CLI, sent as JSON
  ASSERT_TRUE(beta.is_object());

  CommandResult list = Fabloc({"sites", "--grpc", server_->grpc_target(), "--json"});
  ASSERT_EQ(list.exit_code, 0) << list;
  const nlohmann::json sites = nlohmann::json::parse(list.out, nullptr, false);
  std::vector<std::string> names;
  for (const nlohmann::json& site : sites["sites"]) names.push_back(site["name"]);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"alpha", "beta"}));

  CommandResult table = Fabloc({"sites", "--http", HttpAddress()});
  ASSERT_EQ(table.exit_code, 0) << table;
  EXPECT_NE(table.out.find("alpha"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("serving"), std::string::npos) << table.out;

  CommandResult show = Fabloc({"sites", "show", "beta", "--http", HttpAddress(), "--json"});
  ASSERT_EQ(show.exit_code, 0) << show;
  const nlohmann::json site = nlohmann::json::parse(show.out, nullptr, false);
  EXPECT_EQ(site["name"], "beta");
  EXPECT_EQ(site["modelVersion"], beta["site"]["modelVersion"]);
  EXPECT_EQ(site["places"], beta["site"]["places"]);
  EXPECT_EQ(site["state"], "SERVING");

  CommandResult removed = Fabloc({"sites", "delete", "alpha", "--grpc", server_->grpc_target()});
  EXPECT_EQ(removed.exit_code, 0) << removed;
  EXPECT_NE(removed.out.find("deleted site alpha"), std::string::npos) << removed;
  EXPECT_EQ(Fabloc({"sites", "delete", "alpha", "--grpc", server_->grpc_target()}).exit_code, 3);
  EXPECT_EQ(Fabloc({"sites", "show", "alpha", "--http", HttpAddress()}).exit_code, 3);
  CommandResult after = Fabloc({"sites", "--json", "--http", HttpAddress()});
  ASSERT_EQ(after.exit_code, 0) << after;
  EXPECT_EQ(nlohmann::json::parse(after.out, nullptr, false)["sites"].size(), 1u) << after.out;
}

TEST_F(CliTest, RetrainingChangesTheModelVersion) {
  const std::string first = Train("tiny", "--grpc")["site"]["modelVersion"];
  // The same scans gzip-compressed: the CLI reads either.
  CommandResult gzip = RunCommand({"gzip", "-k", csv_});
  ASSERT_EQ(gzip.exit_code, 0) << gzip;
  csv_ += ".gz";
  const nlohmann::json retrained = Train("tiny", "--http");
  EXPECT_EQ(retrained["scans"], kRows);
  const std::string second = retrained["site"]["modelVersion"];
  EXPECT_NE(first, second);
  CommandResult show = Fabloc({"sites", "show", "tiny", "--grpc", server_->grpc_target(), "--json"});
  ASSERT_EQ(show.exit_code, 0) << show;
  EXPECT_EQ(nlohmann::json::parse(show.out, nullptr, false)["modelVersion"], second);
}

TEST_F(CliTest, BenchSendsExactlyTheRequestsAskedForOverBothProtocols) {
  Train("tiny", "--grpc");
  for (const auto& [flag, address] :
       {std::pair{std::string("--grpc"), server_->grpc_target()},
        std::pair{std::string("--http"), HttpAddress()}}) {
    CommandResult bench = Fabloc({"bench", flag, address, "--site", "tiny", "--scans", csv_,
                                  "--requests", "120", "--connections", "2", "--json"});
    ASSERT_EQ(bench.exit_code, 0) << bench;
    const nlohmann::json figures = nlohmann::json::parse(bench.out, nullptr, false);
    ASSERT_TRUE(figures.is_object()) << bench.out;
    EXPECT_EQ(figures["protocol"], flag.substr(2));
    EXPECT_EQ(figures["requests_ok"], 120);
    EXPECT_EQ(figures["requests_failed"], 0);
    EXPECT_GT(figures["requests_per_second"].get<double>(), 0);
    EXPECT_LE(figures["latency_ms"]["p50"].get<double>(), figures["latency_ms"]["p99"].get<double>());
  }
}

TEST_F(CliTest, BenchAtAFixedRateSendsOnScheduleOverBothProtocols) {
  Train("tiny", "--grpc");
  for (const auto& [flag, address] :
       {std::pair{std::string("--grpc"), server_->grpc_target()},
        std::pair{std::string("--http"), HttpAddress()}}) {
    CommandResult bench = Fabloc({"bench", flag, address, "--site", "tiny", "--scans", csv_,
                                  "--requests", "60", "--rate", "200", "--connections", "2",
                                  "--json"});
    ASSERT_EQ(bench.exit_code, 0) << bench;
    const nlohmann::json figures = nlohmann::json::parse(bench.out, nullptr, false);
    ASSERT_TRUE(figures.is_object()) << bench.out;
    EXPECT_EQ(figures["requests_ok"], 60);
    EXPECT_EQ(figures["requests_failed"], 0);
    EXPECT_EQ(figures["offered_rate"], 200.0);
    // The 60th request is due 59/200 s after the first: an open loop cannot finish sooner.
    EXPECT_GE(figures["seconds"].get<double>(), 59.0 / 200);
  }
}

TEST_F(CliTest, BenchOfBatchesCountsScansOverBothProtocols) {
  Train("tiny", "--grpc");
  for (const auto& [flag, address] :
       {std::pair{std::string("--grpc"), server_->grpc_target()},
        std::pair{std::string("--http"), HttpAddress()}}) {
    CommandResult bench = Fabloc({"bench", flag, address, "--site", "tiny", "--scans", csv_,
                                  "--requests", "20", "--call", "batch", "--batch-size", "5",
                                  "--connections", "2", "--json"});
    ASSERT_EQ(bench.exit_code, 0) << bench;
    const nlohmann::json figures = nlohmann::json::parse(bench.out, nullptr, false);
    ASSERT_TRUE(figures.is_object()) << bench.out;
    EXPECT_EQ(figures["requests_ok"], 20);
    EXPECT_EQ(figures["requests_failed"], 0);
    EXPECT_DOUBLE_EQ(figures["scans_per_second"].get<double>(),
                     5 * figures["requests_per_second"].get<double>());
  }
  // A batch larger than the server takes is refused before any load is sent.
  EXPECT_NE(Fabloc({"bench", "--grpc", server_->grpc_target(), "--site", "tiny", "--scans", csv_,
                    "--requests", "1", "--call", "batch", "--batch-size", "1001"}).exit_code, 0);
}

TEST_F(CliTest, UnknownSiteExitsThree) {
  CommandResult grpc = Fabloc({"localize", "--grpc", server_->grpc_target(), "--site", "nowhere",
                               "WAP001=-60"});
  EXPECT_EQ(grpc.exit_code, 3) << grpc;
  EXPECT_NE(grpc.err.find("NOT_FOUND"), std::string::npos) << grpc;
  EXPECT_NE(grpc.err.find("nowhere"), std::string::npos) << grpc;
  CommandResult http = Fabloc({"localize", "--http", HttpAddress(), "--site", "nowhere",
                               "WAP001=-60"});
  EXPECT_EQ(http.exit_code, 3) << http;
  EXPECT_EQ(Fabloc({"bench", "--grpc", server_->grpc_target(), "--site", "nowhere", "--scans",
                    csv_, "-n", "10"}).exit_code, 3);
}

TEST_F(CliTest, RequestTheServerRefusesExitsOne) {
  Train("tiny", "--grpc");
  // A well-formed request the server refuses: a reading with an empty BSSID.
  CommandResult r = Fabloc({"localize", "--grpc", server_->grpc_target(), "--json"},
                           R"({"site":"tiny","readings":[{"bssid":"","rssiDbm":-60}]})");
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_NE(r.err.find("INVALID_ARGUMENT"), std::string::npos) << r;
}

TEST(CliAuth, TokenFromFlagOrEnvironmentIsSentOverBothProtocols) {
  testing::ScopedTempDir work("fabloc-cli-auth");
  const std::string keys = work.path() + "/keys.json";
  testing::WriteKeyFile(keys, {testing::KeyJson("ops", "s3cret-admin", "admin", R"(["*"])")});
  testing::ServerProcessOptions options;
  options.args = {"--api-keys", keys};
  std::unique_ptr<ServerProcess> server = ServerProcess::Start(options);
  ASSERT_NE(server, nullptr);
  const std::string http = "127.0.0.1:" + std::to_string(server->http_port());

  for (const auto& [flag, address] : {std::pair{std::string("--grpc"), server->grpc_target()},
                                      std::pair{std::string("--http"), http}}) {
    CommandResult anonymous = RunCommand({FABLOC_CLI_BIN, "sites", flag, address});
    EXPECT_EQ(anonymous.exit_code, 1) << anonymous;
    EXPECT_NE(anonymous.err.find("UNAUTHENTICATED"), std::string::npos) << anonymous;
    CommandResult wrong = RunCommand({FABLOC_CLI_BIN, "sites", flag, address, "--token", "guess"});
    EXPECT_EQ(wrong.exit_code, 1) << wrong;
    CommandResult with_flag =
        RunCommand({FABLOC_CLI_BIN, "sites", flag, address, "--token", "s3cret-admin"});
    EXPECT_EQ(with_flag.exit_code, 0) << with_flag;
    CommandResult with_env = RunCommand({FABLOC_CLI_BIN, "sites", flag, address}, "",
                                        {{"FABLOC_TOKEN", "s3cret-admin"}});
    EXPECT_EQ(with_env.exit_code, 0) << with_env;
  }
}

TEST(CliTls, TlsCaTrustsTheServerOverBothProtocolsAndAnUntrustedServerExitsFour) {
  testing::ScopedTempDir work("fabloc-cli-tls");
  ASSERT_TRUE(testing::MakeSelfSignedCertificate(work.path(), "server"));
  ASSERT_TRUE(testing::MakeSelfSignedCertificate(work.path(), "stranger"));
  testing::ServerProcessOptions options;
  options.args = {"--tls-cert", work.path() + "/server.crt", "--tls-key", work.path() + "/server.key"};
  std::unique_ptr<ServerProcess> server = ServerProcess::Start(options);
  ASSERT_NE(server, nullptr);
  const std::string http = "127.0.0.1:" + std::to_string(server->http_port());

  for (const auto& [flag, address] : {std::pair{std::string("--grpc"), server->grpc_target()},
                                      std::pair{std::string("--http"), http}}) {
    CommandResult trusted = RunCommand(
        {FABLOC_CLI_BIN, "sites", flag, address, "--tls-ca", work.path() + "/server.crt"});
    EXPECT_EQ(trusted.exit_code, 0) << flag << " " << trusted;
    // A certificate signed by someone else: no answer is trusted.
    CommandResult untrusted = RunCommand({FABLOC_CLI_BIN, "sites", flag, address, "--tls-ca",
                                          work.path() + "/stranger.crt", "--timeout", "5"});
    EXPECT_EQ(untrusted.exit_code, 4) << flag << " " << untrusted;
  }
  CommandResult missing_ca = RunCommand(
      {FABLOC_CLI_BIN, "sites", "--grpc", server->grpc_target(), "--tls-ca", "/no/such/ca.pem"});
  EXPECT_EQ(missing_ca.exit_code, 2) << missing_ca;
  EXPECT_NE(missing_ca.err.find("/no/such/ca.pem"), std::string::npos) << missing_ca;
}

TEST(CliExitCodes, UnreachableServerExitsFour) {
  const std::string address = "127.0.0.1:" + std::to_string(testing::PickFreePort());
  for (const char* flag : {"--grpc", "--http"}) {
    CommandResult r = RunCommand({FABLOC_CLI_BIN, "sites", flag, address, "--timeout", "5"});
    EXPECT_EQ(r.exit_code, 4) << flag << " " << r;
    EXPECT_NE(r.err.find(address), std::string::npos) << r;
  }
}

TEST(CliExitCodes, BadUsageExitsTwo) {
  const std::string cli = FABLOC_CLI_BIN;
  const std::vector<std::vector<std::string>> bad = {
      {cli},                                                        // no subcommand
      {cli, "frobnicate"},                                          // unknown subcommand
      {cli, "localize", "--site", "s", "WAP001"},                   // reading without =RSSI
      {cli, "localize", "--site", "s", "WAP001=loud"},              // RSSI not a number
      {cli, "localize", "--grpc", "a:1", "--http", "b:2", "--site", "s", "WAP001=-60"},
      {cli, "train", "/no/such/file.csv"},                          // --site missing
      {cli, "train", "--site", "s", "/no/such/file.csv"},           // unreadable file
      {cli, "train", "--site", "s", "--pzge", "0.3", "/no/such/file.csv"},  // pzge without pzgne
      {cli, "sites", "show"},                                       // no site name
      {cli, "localize", "--http", "no-port", "--site", "s", "WAP001=-60"},  // bad address
  };
  for (const std::vector<std::string>& argv : bad) {
    CommandResult r = RunCommand(argv, "");
    std::string joined;
    for (const std::string& a : argv) joined += a + " ";
    EXPECT_EQ(r.exit_code, 2) << joined << "\n" << r;
    EXPECT_FALSE(r.err.empty()) << joined;
  }
}

TEST(CliExitCodes, HelpDocumentsTheExitCodes) {
  CommandResult r = RunCommand({FABLOC_CLI_BIN, "--help"});
  EXPECT_EQ(r.exit_code, 0) << r;
  for (const char* line : {"0  success", "2  usage", "3  not found", "4  unavailable"}) {
    EXPECT_NE(r.out.find(line), std::string::npos) << line << "\n" << r.out;
  }
}

}  // namespace
}  // namespace fabloc
