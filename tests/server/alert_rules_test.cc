// Tests of the alerting rules operators load (deploy/prometheus/fabloc-alerts.yaml): they are valid
// Prometheus rules (promtool, from Debian's prometheus package), each alert fires on its case in
// tests/server/alert_rules_cases.yaml and stays quiet on a healthy replica, and a real server's
// /metrics is valid exposition that holds every metric and label the rules read, so that renaming
// a metric cannot silently blind an alert.
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/site_model.h"
#include "tests/testing/http_call.h"
#include "tests/testing/run_command.h"
#include "tests/testing/server_process.h"
#include "tests/testing/small_model.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc::server {
namespace {

namespace fs = std::filesystem;
using testing::CommandResult;
using testing::HttpCall;
using testing::RunCommand;
using testing::ScopedTempDir;
using testing::ServerProcess;
using ::testing::HasSubstr;

const std::string kRules = std::string(FABLOC_SOURCE_DIR) + "/deploy/prometheus/fabloc-alerts.yaml";
const std::string kCases = std::string(FABLOC_SOURCE_DIR) + "/tests/server/alert_rules_cases.yaml";

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every match of `pattern`'s first group in `text`.
std::vector<std::string> Captures(const std::string& text, const std::regex& pattern) {
  std::vector<std::string> out;
  for (std::sregex_iterator it(text.begin(), text.end(), pattern), end; it != end; ++it) out.push_back((*it)[1]);
  return out;
}

// The rules' PromQL: every `expr:` value, with the lines a folded (`>`) one continues on.
std::string RuleExpressions(const std::string& rules) {
  std::istringstream in(rules);
  std::string line, out;
  bool in_expr = false;
  while (std::getline(in, line)) {
    const size_t at = line.find("expr:");
    if (at != std::string::npos) {
      out += line.substr(at + 5) + "\n";
      in_expr = true;
    } else if (in_expr && line.rfind("          ", 0) == 0 && line.find(':') == std::string::npos) {
      out += line + "\n";
    } else {
      in_expr = false;
    }
  }
  return out;
}

void ExpectPromtoolAvailable() {
  const CommandResult version = RunCommand({"promtool", "--version"});
  ASSERT_EQ(version.exit_code, 0) << "promtool (Debian's prometheus package, tools/install-deps.sh) is needed: "
                                  << version;
}

TEST(AlertRulesTest, AreValidRulesAndEachAlertFiresOnItsCaseAndNotOnAHealthyReplica) {
  ExpectPromtoolAvailable();
  const CommandResult checked = RunCommand({"promtool", "check", "rules", kRules});
  EXPECT_EQ(checked.exit_code, 0) << checked;
  EXPECT_THAT(checked.out, HasSubstr("SUCCESS"));
  const CommandResult cases = RunCommand({"promtool", "test", "rules", kCases});
  EXPECT_EQ(cases.exit_code, 0) << cases;

  // Every alert has a case that expects it to fire, and one that expects it quiet.
  const std::string rules = Slurp(kRules), case_text = Slurp(kCases);
  const std::vector<std::string> alerts = Captures(rules, std::regex(R"(- alert: (\w+))"));
  EXPECT_GE(alerts.size(), 10u);
  for (const std::string& alert : alerts) {
    const std::regex fires("alertname: " + alert + R"(\s+exp_alerts:\s+- exp_labels)");
    const std::regex quiet("alertname: " + alert + R"(\s+exp_alerts: \[\])");
    EXPECT_TRUE(std::regex_search(case_text, fires)) << alert << " has no case where it fires";
    EXPECT_TRUE(std::regex_search(case_text, quiet)) << alert << " has no case where it stays quiet";
    EXPECT_THAT(Slurp(std::string(FABLOC_SOURCE_DIR) + "/docs/operations.md"), HasSubstr("### " + alert))
        << alert << " has no section in docs/operations.md, where its runbook link points";
  }
}

// A model directory with a site that serves while its newest stored version is corrupt (its last
// load failed) and a site whose only version is corrupt (no model): the two states the site alerts
// read.
void WriteModelDir(const std::string& dir) {
  const std::shared_ptr<const SiteModel> model = testing::SmallModel(7);
  ASSERT_NE(model, nullptr);
  fs::create_directories(dir + "/campus");
  fs::create_directories(dir + "/lonely");
  ASSERT_TRUE(SaveModelFile(*model, dir + "/campus/000001.fabloc").ok());
  std::string bytes = Slurp(dir + "/campus/000001.fabloc");
  ASSERT_FALSE(bytes.empty());
  bytes[bytes.size() / 2] ^= 0x5a;
  std::ofstream(dir + "/campus/000002.fabloc", std::ios::binary) << bytes;
  std::ofstream(dir + "/lonely/000001.fabloc", std::ios::binary) << bytes.substr(0, bytes.size() / 3);
}

TEST(AlertRulesTest, ARealServersMetricsAreValidAndHoldEveryMetricAndLabelTheRulesRead) {
  ExpectPromtoolAvailable();
  ScopedTempDir models;
  WriteModelDir(models.path());
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  // Requests of each kind the rules count: an answered localize, a refused one, a batch.
  testing::SyntheticSiteOptions site;
  site.buildings = 1;
  site.seed = 7;
  const std::vector<LabelledScan> scans = testing::MakeSyntheticSite(site);
  std::string readings;
  for (const Reading& r : scans[0].readings) {
    readings += std::string(readings.empty() ? "" : ",") + R"({"bssid":")" + r.bssid + R"(","rssiDbm":)" +
                std::to_string(r.rssi_dbm) + "}";
  }
  const std::string scan = R"({"readings":[)" + readings + "]}";
  EXPECT_EQ(HttpCall(server->http_base(), "POST", "/v1/sites/campus:localize", scan).status, 200);
  EXPECT_EQ(HttpCall(server->http_base(), "POST", "/v1/sites/lonely:localize", scan).status, 503);
  const std::string batch = R"({"scans":[)" + scan + "]}";
  EXPECT_EQ(HttpCall(server->http_base(), "POST", "/v1/sites/campus:localizeBatch", batch).status, 200);
  const testing::HttpAnswer metrics = HttpCall(server->http_base(), "GET", "/metrics");
  ASSERT_EQ(metrics.status, 200) << metrics;

  const CommandResult lint = RunCommand({"promtool", "check", "metrics"}, metrics.body);
  EXPECT_EQ(lint.exit_code, 0) << lint;
  EXPECT_EQ(lint.out + lint.err, "") << "promtool's lint of the exposition";

  // The labels of each metric name in the scrape (a histogram's series under its _bucket name).
  std::map<std::string, std::set<std::string>> labels_of;
  std::istringstream lines(metrics.body);
  std::string line;
  const std::regex sample(R"(^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? )"), label(R"(([a-zA-Z_]\w*)=")");
  while (std::getline(lines, line)) {
    std::smatch m;
    if (line.empty() || line[0] == '#' || !std::regex_search(line, m, sample)) continue;
    std::set<std::string>& names = labels_of[m[1]];
    const std::string braces = m[2];
    for (const std::string& name : Captures(braces, label)) names.insert(name);
  }
  const std::string exprs = RuleExpressions(Slurp(kRules));
  ASSERT_THAT(exprs, HasSubstr("fabloc_site_state"));
  const std::vector<std::string> metric_names =
      Captures(exprs, std::regex(R"(\b((?:fabloc|process)_[a-z_]+)\b)"));
  EXPECT_GE(metric_names.size(), 10u);
  for (const std::string& name : metric_names) {
    EXPECT_TRUE(labels_of.count(name)) << "the rules read " << name << ", which the server does not export:\n"
                                       << metrics.body;
  }
  // Each selector's matchers name labels the metric has (job and instance come from the scrape).
  const std::regex selector(R"(\b((?:fabloc|process)_[a-z_]+)\{([^}]*)\})"), matcher(R"(([a-z_]+)\s*(?:=~|!=|!~|=))");
  for (std::sregex_iterator it(exprs.begin(), exprs.end(), selector), end; it != end; ++it) {
    const std::string name = (*it)[1], matchers = (*it)[2];
    for (const std::string& label_name : Captures(matchers, matcher)) {
      if (label_name == "job" || label_name == "instance") continue;
      EXPECT_TRUE(labels_of[name].count(label_name)) << name << " has no label " << label_name;
    }
  }
  // The site gauges as the site alerts read them.
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_site_error{site=\"campus\"} 1\n"));
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_site_state{site=\"campus\",state=\"SERVING\"} 1\n"));
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_site_error{site=\"lonely\"} 1\n"));
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_site_state{site=\"lonely\",state=\"FAILED\"} 1\n"));
  // A site without a model has its refusals counted under its own name.
  EXPECT_THAT(metrics.body, HasSubstr(R"(fabloc_requests_total{protocol="http",method="Localize",site="lonely",)"
                                      R"(code="UNAVAILABLE"} 1)"));
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// A site whose model loads and trains cleanly reports no error, and the process figures are the
// server's own: its start time is not in the future and its resident memory holds at least its model.
TEST(AlertRulesTest, AHealthySiteReportsNoErrorAndTheProcessFiguresAreTheServers) {
  ScopedTempDir models;
  const std::shared_ptr<const SiteModel> model = testing::SmallModel(7);
  ASSERT_NE(model, nullptr);
  fs::create_directories(models.path() + "/campus");
  ASSERT_TRUE(SaveModelFile(*model, models.path() + "/campus/000001.fabloc").ok());
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  const testing::HttpAnswer metrics = HttpCall(server->http_base(), "GET", "/metrics");
  ASSERT_EQ(metrics.status, 200) << metrics;
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_site_error{site=\"campus\"} 0\n"));
  auto value = [&](const std::string& name) {
    const size_t at = metrics.body.find("\n" + name + " ");
    EXPECT_NE(at, std::string::npos) << name << " missing:\n" << metrics.body;
    return at == std::string::npos ? -1.0 : std::stod(metrics.body.substr(at + name.size() + 2));
  };
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const double started = value("process_start_time_seconds");
  EXPECT_GT(started, now - 600.0);
  EXPECT_LE(started, now + 5.0);
  // The server's own memory, not this test's: the model file's bytes and more.
  const double model_bytes = static_cast<double>(fs::file_size(models.path() + "/campus/000001.fabloc"));
  EXPECT_GT(value("process_resident_memory_bytes"), model_bytes);
  EXPECT_GT(value("process_open_fds"), 3.0);
  EXPECT_GE(value("process_max_fds"), value("process_open_fds"));
  EXPECT_GE(value("process_cpu_seconds_total"), 0.0);
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// The build the alerts compare across replicas is the one `fabloc-server --version` names, with the
// model file format this build writes.
TEST(AlertRulesTest, BuildInfoNamesTheReleaseAndModelFormatThatVersionPrints) {
  const CommandResult version = RunCommand({FABLOC_SERVER_BIN, "--version"});
  ASSERT_EQ(version.exit_code, 0) << version;
  std::smatch printed;
  const std::regex form(R"(^fabloc-server (\d+\.\d+\.\d+) \(model file format (\d+)\))");
  ASSERT_TRUE(std::regex_search(version.out, printed, form)) << version;
  EXPECT_EQ(printed[2].str(), std::to_string(ModelFileFormat()));
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  const testing::HttpAnswer metrics = HttpCall(server->http_base(), "GET", "/metrics");
  ASSERT_EQ(metrics.status, 200) << metrics;
  EXPECT_THAT(metrics.body, HasSubstr("fabloc_build_info{version=\"" + printed[1].str() + "\",model_format=\"" +
                                      printed[2].str() + "\"} 1\n"));
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

}  // namespace
}  // namespace fabloc::server
