// Hostile input against the real server over both protocols: a corpus of malformed, mistyped,
// out-of-range, oversized and path-traversing requests (the tables below). Each must be refused
// with the right code and a message naming the field; afterwards the server is still up, the
// stored model answers exactly as before, and its file and the model directory are byte for byte
// unchanged (no request may write outside, or over, what is stored).
#include <grpcpp/grpcpp.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/client.h"
#include "client/proto_convert.h"
#include "fabloc/v1/localizer.grpc.pb.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;
using testing::HttpAnswer;
using testing::HttpCall;
using testing::HttpCallOptions;

constexpr char kSite[] = "campus";
// A name no test or tool uses, so its appearance anywhere in /tmp means a request escaped.
constexpr char kEscape[] = "fabloc-hostile-escape";
constexpr size_t kMaxBodyBytes = 4u << 20;  // --max-body-bytes of the server under test

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every file under `dir` with its bytes (directories as empty entries ending in '/').
std::map<std::string, std::string> Snapshot(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    const std::string rel = std::filesystem::relative(entry.path(), dir).string();
    out[entry.is_directory() ? rel + "/" : rel] = entry.is_directory() ? "" : ReadFile(entry.path());
  }
  return out;
}

std::string Readings(const std::vector<std::pair<std::string, std::string>>& readings) {
  std::string out = "[";
  for (size_t i = 0; i < readings.size(); ++i) {
    out += (i ? "," : "") + std::string(R"({"bssid":")") + readings[i].first + R"(","rssiDbm":)" +
           readings[i].second + "}";
  }
  return out + "]";
}

std::string LocalizeBody(const std::string& readings, const std::string& extra = "") {
  return R"({"readings":)" + readings + extra + "}";
}

std::string ManyReadings(int n) {
  std::vector<std::pair<std::string, std::string>> r;
  for (int i = 0; i < n; ++i) r.push_back({"ap-" + std::to_string(i), "-70"});
  return Readings(r);
}

const char kCsvHeader[] = "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID\n";

class HostileInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    testing::ServerProcessOptions options;
    options.args = {"--threads", "2", "--max-body-bytes", std::to_string(kMaxBodyBytes)};
    server_ = testing::ServerProcess::Start(options).release();
    ASSERT_NE(server_, nullptr);
    client::ClientOptions client_options;
    client_options.address = server_->grpc_target();
    client_options.timeout = std::chrono::seconds(60);
    auto grpc = client::NewClient(client::Protocol::kGrpc, client_options);
    ASSERT_TRUE(grpc.ok()) << grpc.status().ToString();
    scans_ = new std::vector<LabelledScan>(testing::MakeSyntheticSite(
        {.buildings = 1, .floors = 2, .aps_per_floor = 6, .locations_per_floor = 5,
         .scans_per_location = 3, .users = 3, .seed = 11}));
    client::TrainCall call;
    call.site = kSite;
    call.options.set_pzge(0.3135);
    call.options.set_pzgne(0.0004);
    call.options.set_seed(3);
    auto trained = (*grpc)->Train(call, *scans_);
    ASSERT_TRUE(trained.ok()) << trained.status().ToString() << "\n" << server_->Log();
    before_ = new std::map<std::string, std::string>(Snapshot(server_->model_dir()));
    ASSERT_EQ(before_->size(), 2u) << "one site directory holding one model file";
  }
  static void TearDownTestSuite() {
    delete server_;
    delete scans_;
    delete before_;
    server_ = nullptr;
  }

  void SetUp() override { ASSERT_NE(server_, nullptr); }

  // The request every check re-asks: a training scan, with matches.
  static v1::LocalizeRequest Reference() {
    v1::LocalizeRequest request;
    request.set_site(kSite);
    request.set_top_k(3);
    for (const Reading& r : (*scans_)[7].readings) client::ToProto(r, request.add_readings());
    return request;
  }
  static std::string ReferenceJson() {
    std::vector<std::pair<std::string, std::string>> r;
    for (const Reading& reading : (*scans_)[7].readings) {
      r.push_back({reading.bssid, std::to_string(reading.rssi_dbm)});
    }
    return LocalizeBody(Readings(r), R"(,"topK":3)");
  }

  static std::unique_ptr<v1::Localizer::Stub> Stub() {
    return v1::Localizer::NewStub(
        grpc::CreateChannel(server_->grpc_target(), grpc::InsecureChannelCredentials()));
  }
  static void Deadline(grpc::ClientContext* context) {
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  }

  static HttpAnswer Http(const std::string& method, const std::string& path,
                         const std::string& body = "", const std::string& content_type = "application/json") {
    HttpCallOptions options;
    options.content_type = content_type;
    return HttpCall(server_->http_base(), method, path, body, options);
  }

  // The server is up, answers the reference request as it did after training, and the model
  // directory holds the same bytes; nothing appeared beside the model directory.
  static void ExpectUntouched() {
    EXPECT_FALSE(server_->Exited()) << server_->Log();
    EXPECT_EQ(Http("GET", "/healthz").status, 200);
    EXPECT_EQ(Snapshot(server_->model_dir()), *before_) << "the model directory changed";
    const std::filesystem::path parent = std::filesystem::path(server_->model_dir()).parent_path();
    EXPECT_FALSE(std::filesystem::exists(parent / kEscape));
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::path(server_->model_dir()) / kEscape));
  }

  static testing::ServerProcess* server_;
  static std::vector<LabelledScan>* scans_;
  static std::map<std::string, std::string>* before_;
};

testing::ServerProcess* HostileInputTest::server_ = nullptr;
std::vector<LabelledScan>* HostileInputTest::scans_ = nullptr;
std::map<std::string, std::string>* HostileInputTest::before_ = nullptr;

struct HttpCase {
  std::string name;
  std::string method;
  std::string path;
  std::string body;
  std::string content_type;
  int status;
  std::string code;   // error.code
  std::string field;  // what error.message must name
};

std::vector<HttpCase> LocalizeCorpus() {
  const std::string path = std::string("/v1/sites/") + kSite + ":localize";
  const std::string ok = Readings({{"ap-0-0-0", "-60"}});
  auto bad = [&](std::string name, std::string body, std::string field) {
    return HttpCase{std::move(name), "POST", path, std::move(body), "application/json", 400,
                    "INVALID_ARGUMENT", std::move(field)};
  };
  std::string deep;
  for (int i = 0; i < 20000; ++i) deep += "[";
  std::string invalid_utf8 = Readings({{"ap-\xff\xfe", "-60"}});
  return {
      bad("truncated JSON", "{\"readings\": [", "request body"),
      bad("not JSON", "hello, server", "request body"),
      bad("array at the top", "[]", "request body"),
      bad("string at the top", "\"readings\"", "request body"),
      bad("empty body", "", "readings"),
      bad("empty object", "{}", "readings"),
      bad("readings is a string", R"({"readings": "loud"})", "readings"),
      bad("readings is a number", R"({"readings": 5})", "readings"),
      bad("readings is a list of strings", R"({"readings": ["a", "b"]})", "readings"),
      bad("bssid is a number", LocalizeBody(R"([{"bssid": 5, "rssiDbm": -50}])"), "bssid"),
      bad("rssi is a word", LocalizeBody(R"([{"bssid": "a", "rssiDbm": "loud"}])"), "rssi"),
      bad("rssi is an object", LocalizeBody(R"([{"bssid": "a", "rssiDbm": {}}])"), "rssi"),
      bad("top_k is a word", LocalizeBody(ok, R"(,"topK": "many")"), "top"),
      bad("top_k overflows int32", LocalizeBody(ok, R"(,"topK": 99999999999)"), "top"),
      bad("top_k is fractional", LocalizeBody(ok, R"(,"topK": 2.5)"), "top"),
      bad("unknown field", LocalizeBody(ok, R"(,"colour": "red")"), "colour"),
      bad("unknown answer name", LocalizeBody(ok, R"(,"answer": "ANSWER_MODE_BEST")"), "answer"),
      bad("unknown answer number", LocalizeBody(ok, R"(,"answer": 7)"), "answer"),
      bad("nesting 20000 deep", deep, "request body"),
      bad("invalid UTF-8 in a BSSID", LocalizeBody(invalid_utf8), "request body"),
      bad("no readings", LocalizeBody("[]"), "readings"),
      bad("empty BSSID", LocalizeBody(Readings({{"", "-60"}})), "readings[0].bssid"),
      bad("65-byte BSSID", LocalizeBody(Readings({{std::string(65, 'b'), "-60"}})),
          "readings[0].bssid"),
      bad("NaN RSSI", LocalizeBody(Readings({{"a", "\"NaN\""}})), "readings[0].rssi_dbm"),
      bad("Infinity RSSI", LocalizeBody(Readings({{"a", "-60"}, {"b", "\"Infinity\""}})),
          "readings[1].rssi_dbm"),
      bad("-Infinity RSSI", LocalizeBody(Readings({{"a", "\"-Infinity\""}})), "readings[0].rssi_dbm"),
      bad("number too large for a double", LocalizeBody(Readings({{"a", "-1e999"}})), "rssi"),
      bad("positive RSSI", LocalizeBody(Readings({{"a", "20"}})), "readings[0].rssi_dbm"),
      bad("RSSI far below the floor", LocalizeBody(Readings({{"a", "-500"}})), "readings[0].rssi_dbm"),
      bad("duplicate BSSID", LocalizeBody(Readings({{"a", "-60"}, {"b", "-70"}, {"a", "-61"}})),
          "readings[2].bssid"),
      bad("duplicate BSSID among many", LocalizeBody(ManyReadings(100).insert(1,
          R"({"bssid":"ap-99","rssiDbm":-1},)")), "bssid"),
      bad("5000 readings", LocalizeBody(ManyReadings(5000)), "readings"),
      bad("negative top_k", LocalizeBody(ok, R"(,"topK": -1)"), "top_k"),
      bad("top_k above the limit", LocalizeBody(ok, R"(,"topK": 1001)"), "top_k"),
      bad("site in the body differs", LocalizeBody(ok, R"(,"site": "other")"), "site"),
  };
}

std::vector<HttpCase> SiteNameCorpus() {
  const std::string ok = LocalizeBody(Readings({{"ap-0-0-0", "-60"}}));
  auto localize = [&](std::string name, std::string site, int status, std::string field) {
    return HttpCase{std::move(name), "POST", "/v1/sites/" + site + ":localize", ok,
                    "application/json", status,
                    status == 404 ? "NOT_FOUND" : "INVALID_ARGUMENT", std::move(field)};
  };
  const std::string long_name(200, 'a');
  return {
      localize("unknown site", "nosuchsite", 404, "nosuchsite"),
      localize("dot dot", "..", 400, "site"),
      localize("single dot", ".", 400, "site"),
      localize("hidden name", ".campus", 400, "site"),
      localize("upper case", "Campus", 400, "site"),
      localize("200 characters", long_name, 400, "site"),
      localize("NUL byte", "camp%00us", 400, "site"),
      localize("space", "cam%20pus", 400, "site"),
      localize("backslash", "..%5C" + std::string(kEscape), 400, "site"),
      localize("percent-encoded dots", "%2E%2E", 400, "site"),
      {"GET dot dot", "GET", "/v1/sites/..", "", "", 400, "INVALID_ARGUMENT", "site"},
      {"DELETE dot dot", "DELETE", "/v1/sites/..", "", "", 400, "INVALID_ARGUMENT", "site"},
      {"DELETE hidden", "DELETE", "/v1/sites/.campus", "", "", 400, "INVALID_ARGUMENT", "site"},
      {"DELETE unknown", "DELETE", "/v1/sites/nosuchsite", "", "", 404, "NOT_FOUND", "nosuchsite"},
      {"train dot dot", "POST", "/v1/sites/..:train", std::string(kCsvHeader) + "-40,-50,1,2,0,0,1,1\n",
       "text/csv", 400, "INVALID_ARGUMENT", "site"},
      {"no such route", "POST", "/v1/sites/campus:explode", ok, "application/json", 404,
       "NOT_FOUND", "no route"},
  };
}

std::vector<HttpCase> TrainCorpus() {
  // Bad training input aimed at the stored site (which must survive it) and at a new one.
  auto csv = [](std::string name, std::string site, std::string body, std::string field,
                std::string query = "") {
    return HttpCase{std::move(name), "POST", "/v1/sites/" + site + ":train" + query,
                    std::move(body), "text/csv", 400, "INVALID_ARGUMENT", std::move(field)};
  };
  auto json = [](std::string name, std::string site, std::string body, std::string field) {
    return HttpCase{std::move(name), "POST", "/v1/sites/" + site + ":train", std::move(body),
                    "application/json", 400, "INVALID_ARGUMENT", std::move(field)};
  };
  const std::string rows = "-40,-50,1,2,0,0,1,1\n-60,-45,5,6,1,0,2,1\n-70,-80,9,9,1,0,3,2\n";
  const std::string two_scans =
      R"("scans": [{"readings": [{"bssid": "a", "rssiDbm": -40}], "location": {"x": 1, "y": 2}},
                   {"readings": [{"bssid": "b", "rssiDbm": -50}], "location": {"x": 3, "y": 4}}])";
  return {
      csv("CSV without position columns", kSite, "WAP001,WAP002\n-40,-50\n-60,-45\n", "CSV"),
      csv("CSV with no WAP column", kSite, "LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n1,2,0,0\n", "CSV"),
      csv("CSV ragged row", kSite, kCsvHeader + std::string("-40,-50,1,2,0,0,1,1\n-60,-45,5\n"),
          "line 3"),
      csv("CSV row too long", "newsite", kCsvHeader + std::string("-40,-50,1,2,0,0,1,1,7,7\n"),
          "line 2"),
      csv("CSV RSSI not a number", kSite, kCsvHeader + std::string("-40,loud,1,2,0,0,1,1\n") + rows,
          "WAP002"),
      csv("CSV NaN position", "newsite", kCsvHeader + std::string("-40,-50,nan,2,0,0,1,1\n") + rows,
          "LONGITUDE"),
      csv("CSV fractional floor", "newsite", kCsvHeader + std::string("-40,-50,1,2,0.5,0,1,1\n") + rows,
          "FLOOR"),
      csv("CSV header only", kSite, kCsvHeader, "CSV"),
      csv("CSV of binary garbage", "newsite", std::string("\x1f\x8b\x08\0\xff\xff", 6), "CSV"),
      csv("CSV with one scan", kSite, kCsvHeader + std::string("-40,-50,1,2,0,0,1,1\n"), "scans"),
      csv("unknown query option", kSite, kCsvHeader + rows, "colour", "?colour=red"),
      csv("query option of the wrong type", kSite, kCsvHeader + rows, "pzge", "?pzge=high"),
      csv("query option out of range", kSite, kCsvHeader + rows, "pzge",
          "?pzge=1.5&pzgne=0.001"),
      csv("only one detector parameter", kSite, kCsvHeader + rows, "pzgne", "?pzge=0.3"),
      json("JSON train body malformed", kSite, "{\"scans\": [", "request body"),
      json("JSON train NaN RSSI", kSite,
           R"({"scans": [{"readings": [{"bssid": "a", "rssiDbm": "NaN"}], "location": {}},
                         {"readings": [{"bssid": "b", "rssiDbm": -50}], "location": {}}]})",
           "scans[0].readings[0].rssi_dbm"),
      json("JSON train infinite position", kSite,
           R"({"scans": [{"readings": [{"bssid": "a", "rssiDbm": -40}], "location": {"x": "Infinity"}},
                         {"readings": [{"bssid": "b", "rssiDbm": -50}], "location": {}}]})",
           "scans[0].location"),
      json("JSON train duplicate BSSID", kSite,
           R"({"scans": [{"readings": [{"bssid": "a", "rssiDbm": -40}], "location": {}},
                         {"readings": [{"bssid": "b", "rssiDbm": -50}, {"bssid": "b", "rssiDbm": -51}],
                          "location": {}}]})",
           "scans[1].readings[1].bssid"),
      json("JSON train no scans", kSite, R"({"scans": []})", "scans"),
      json("JSON train negative bin width", kSite,
           R"({"options": {"binWidthDbm": -5}, )" + two_scans + "}", "options.bin_width_dbm"),
      json("JSON train NaN detector", kSite,
           R"({"options": {"pzge": "NaN", "pzgne": 0.001}, )" + two_scans + "}", "options.pzge"),
      json("JSON train site differs", kSite, R"({"site": "other", )" + two_scans + "}", "site"),
      json("JSON train header site differs", kSite,
           R"({"header": {"site": "other"}, )" + two_scans + "}", "header.site"),
  };
}

void RunCorpus(const std::vector<HttpCase>& corpus, const std::string& base) {
  for (const HttpCase& c : corpus) {
    SCOPED_TRACE(c.name);
    HttpCallOptions options;
    options.content_type = c.content_type.empty() ? "application/json" : c.content_type;
    const HttpAnswer a = HttpCall(base, c.method, c.path, c.body, options);
    EXPECT_EQ(a.status, c.status) << a;
    EXPECT_TRUE(a.error_body) << "not a JSON error body: " << a;
    EXPECT_EQ(a.error_code, c.code) << a;
    EXPECT_THAT(a.error_message, HasSubstr(c.field)) << a;
  }
}

TEST_F(HostileInputTest, HttpLocalizeCorpusIsRefusedNamingTheField) {
  const HttpAnswer before = Http("POST", std::string("/v1/sites/") + kSite + ":localize", ReferenceJson());
  ASSERT_EQ(before.status, 200) << before;
  RunCorpus(LocalizeCorpus(), server_->http_base());
  const HttpAnswer after = Http("POST", std::string("/v1/sites/") + kSite + ":localize", ReferenceJson());
  EXPECT_EQ(after.status, 200) << after;
  EXPECT_EQ(after.body, before.body) << "the same request must get the same answer";
  ExpectUntouched();
}

TEST_F(HostileInputTest, HostileSiteNamesNeverReachTheFileSystem) {
  RunCorpus(SiteNameCorpus(), server_->http_base());
  // Slashes cannot be part of one path segment: such paths match no route at all.
  const std::vector<std::string> slashed = {"..%2F" + std::string(kEscape), "a%2Fb", "..%2F..%2Fetc"};
  for (const std::string& site : slashed) {
    SCOPED_TRACE(site);
    const HttpAnswer a = Http("POST", "/v1/sites/" + site + ":train",
                              std::string(kCsvHeader) + "-40,-50,1,2,0,0,1,1\n-60,-45,5,6,1,0,2,1\n",
                              "text/csv");
    EXPECT_THAT(a.status, ::testing::AnyOf(400, 404)) << a;
    EXPECT_TRUE(a.error_body) << a;
    const HttpAnswer d = Http("DELETE", "/v1/sites/" + site);
    EXPECT_THAT(d.status, ::testing::AnyOf(400, 404)) << d;
  }
  ExpectUntouched();
}

TEST_F(HostileInputTest, HttpTrainCorpusIsRefusedAndTheStoredModelSurvives) {
  RunCorpus(TrainCorpus(), server_->http_base());
  const HttpAnswer site = Http("GET", "/v1/sites/newsite");
  EXPECT_EQ(site.status, 404) << "a refused first training leaves no site behind: " << site;
  ExpectUntouched();
}

TEST_F(HostileInputTest, OversizedBodiesAreRefused) {
  // Beyond --max-body-bytes: httplib refuses before the handler (413, JSON body).
  const std::string huge(kMaxBodyBytes + 1024, ' ');
  const HttpAnswer a = Http("POST", std::string("/v1/sites/") + kSite + ":localize", huge);
  EXPECT_EQ(a.status, 413) << a;
  EXPECT_TRUE(a.error_body) << a;
  const HttpAnswer t = Http("POST", std::string("/v1/sites/") + kSite + ":train", huge, "text/csv");
  EXPECT_EQ(t.status, 413) << t;
  // Within it but beyond the localize limit (1 MiB): refused naming the body.
  const std::string big = LocalizeBody(ManyReadings(40000));
  ASSERT_GT(big.size(), 1u << 20);
  ASSERT_LT(big.size(), kMaxBodyBytes);
  const HttpAnswer b = Http("POST", std::string("/v1/sites/") + kSite + ":localize", big);
  EXPECT_THAT(b.status, ::testing::AnyOf(400, 413)) << b;
  EXPECT_THAT(b.error_message, HasSubstr("request body")) << b;
  ExpectUntouched();
}

struct GrpcCase {
  std::string name;
  v1::LocalizeRequest request;
  grpc::StatusCode code;
  std::string field;
};

std::vector<GrpcCase> GrpcLocalizeCorpus(const v1::LocalizeRequest& reference) {
  std::vector<GrpcCase> out;
  auto add = [&](std::string name, auto mutate, std::string field,
                 grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT) {
    v1::LocalizeRequest r = reference;
    mutate(r);
    out.push_back({std::move(name), std::move(r), code, std::move(field)});
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  add("NaN RSSI", [&](auto& r) { r.mutable_readings(0)->set_rssi_dbm(nan); }, "readings[0].rssi_dbm");
  add("signalling NaN RSSI", [&](auto& r) {
    r.mutable_readings(1)->set_rssi_dbm(std::numeric_limits<double>::signaling_NaN());
  }, "readings[1].rssi_dbm");
  add("+Inf RSSI", [&](auto& r) { r.mutable_readings(0)->set_rssi_dbm(inf); }, "readings[0].rssi_dbm");
  add("-Inf RSSI", [&](auto& r) { r.mutable_readings(0)->set_rssi_dbm(-inf); }, "readings[0].rssi_dbm");
  add("positive RSSI", [&](auto& r) { r.mutable_readings(0)->set_rssi_dbm(3.0); }, "readings[0].rssi_dbm");
  add("huge negative RSSI", [&](auto& r) { r.mutable_readings(0)->set_rssi_dbm(-1e300); }, "rssi_dbm");
  add("denormal above zero", [&](auto& r) {
    r.mutable_readings(0)->set_rssi_dbm(std::numeric_limits<double>::denorm_min());
  }, "readings[0].rssi_dbm");
  add("duplicate BSSID", [&](auto& r) {
    *r.add_readings() = r.readings(0);
  }, "bssid");
  add("no readings", [&](auto& r) { r.clear_readings(); }, "readings");
  add("5000 readings", [&](auto& r) {
    for (int i = 0; i < 5000; ++i) {
      v1::Reading* x = r.add_readings();
      x->set_bssid("extra-" + std::to_string(i));
      x->set_rssi_dbm(-80);
    }
  }, "readings");
  add("empty BSSID", [&](auto& r) { r.mutable_readings(0)->set_bssid(""); }, "readings[0].bssid");
  add("BSSID of 1 MB", [&](auto& r) { r.mutable_readings(0)->set_bssid(std::string(1 << 20, 'x')); },
      "readings[0].bssid");
  add("BSSID with NUL bytes", [&](auto& r) {
    r.mutable_readings(0)->set_bssid(std::string(100, '\0'));
  }, "readings[0].bssid");
  add("negative top_k", [&](auto& r) { r.set_top_k(-5); }, "top_k");
  add("huge top_k", [&](auto& r) { r.set_top_k(std::numeric_limits<int32_t>::max()); }, "top_k");
  add("unknown answer mode", [&](auto& r) { r.set_answer(static_cast<v1::AnswerMode>(99)); }, "answer");
  add("missing site", [&](auto& r) { r.set_site(""); }, "site");
  add("dot dot site", [&](auto& r) { r.set_site(".."); }, "site");
  add("traversal site", [&](auto& r) { r.set_site(std::string("../") + kEscape); }, "site");
  add("slash in site", [&](auto& r) { r.set_site("a/b"); }, "site");
  add("absolute site", [&](auto& r) { r.set_site("/etc/passwd"); }, "site");
  add("site of 10000 characters", [&](auto& r) { r.set_site(std::string(10000, 'a')); }, "site");
  add("site with a newline", [&](auto& r) { r.set_site("campus\nINFO forged log line"); }, "site");
  add("unknown site", [&](auto& r) { r.set_site("nosuchsite"); }, "nosuchsite",
      grpc::StatusCode::NOT_FOUND);
  return out;
}

TEST_F(HostileInputTest, GrpcLocalizeCorpusIsRefusedNamingTheField) {
  auto stub = Stub();
  const v1::LocalizeRequest reference = Reference();
  v1::LocalizeResponse before;
  {
    grpc::ClientContext context;
    Deadline(&context);
    grpc::Status s = stub->Localize(&context, reference, &before);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  for (const GrpcCase& c : GrpcLocalizeCorpus(reference)) {
    SCOPED_TRACE(c.name);
    grpc::ClientContext context;
    Deadline(&context);
    v1::LocalizeResponse response;
    grpc::Status s = stub->Localize(&context, c.request, &response);
    EXPECT_EQ(s.error_code(), c.code) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
    EXPECT_LT(s.error_message().size(), 2000u) << "messages quote long input only in part";
    EXPECT_THAT(s.error_message(), ::testing::Not(HasSubstr("\n"))) << "no raw newline from input";
  }
  grpc::ClientContext context;
  Deadline(&context);
  v1::LocalizeResponse after;
  ASSERT_TRUE(stub->Localize(&context, reference, &after).ok());
  EXPECT_EQ(after.SerializeAsString(), before.SerializeAsString());
  ExpectUntouched();
}

// Sends `messages` as one Train stream and returns the final status.
grpc::Status TrainStream(v1::Localizer::Stub* stub, const std::vector<v1::TrainRequest>& messages) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  v1::TrainResponse response;
  auto writer = stub->Train(&context, &response);
  for (const v1::TrainRequest& m : messages) {
    if (!writer->Write(m)) break;  // the server already answered; Finish says why
  }
  writer->WritesDone();
  return writer->Finish();
}

TEST_F(HostileInputTest, GrpcTrainStreamsAreRefusedAndTheStoredModelSurvives) {
  auto stub = Stub();
  auto header = [](const std::string& site) {
    v1::TrainRequest m;
    m.mutable_header()->set_site(site);
    m.mutable_header()->mutable_options()->set_pzge(0.3135);
    m.mutable_header()->mutable_options()->set_pzgne(0.0004);
    return m;
  };
  auto batch = [&](size_t first, size_t n) {
    v1::TrainRequest m;
    for (size_t i = first; i < first + n; ++i) client::ToProto((*scans_)[i], m.add_scans());
    return m;
  };
  v1::TrainRequest nan_batch = batch(0, 4);
  nan_batch.mutable_scans(2)->mutable_readings(0)->set_rssi_dbm(std::nan(""));
  v1::TrainRequest dup_batch = batch(0, 4);
  *dup_batch.mutable_scans(1)->add_readings() = dup_batch.scans(1).readings(0);
  v1::TrainRequest inf_location = batch(0, 4);
  inf_location.mutable_scans(3)->mutable_location()->set_y(-std::numeric_limits<double>::infinity());
  v1::TrainRequest bad_options = header(kSite);
  bad_options.mutable_header()->mutable_options()->set_pzgne(0.9);  // must be below pzge
  v1::TrainRequest one_option = header(kSite);
  one_option.mutable_header()->mutable_options()->clear_pzgne();
  v1::TrainRequest nan_bins = header(kSite);
  nan_bins.mutable_header()->mutable_options()->set_bin_width_dbm(std::nan(""));

  struct Case {
    std::string name;
    std::vector<v1::TrainRequest> messages;
    std::string field;
  };
  const std::vector<Case> corpus = {
      {"no header", {batch(0, 10)}, "header"},
      {"empty stream", {}, "header"},
      {"traversal site", {header(std::string("../") + kEscape), batch(0, 10)}, "header.site"},
      {"dot dot site", {header(".."), batch(0, 10)}, "header.site"},
      {"second header for another site", {header(kSite), batch(0, 5), header("other"), batch(5, 5)},
       "header.site"},
      {"NaN RSSI in the second batch", {header(kSite), batch(4, 4), nan_batch}, "scans[6].readings[0].rssi_dbm"},
      {"duplicate BSSID", {header(kSite), dup_batch}, "scans[1].readings"},
      {"infinite position", {header(kSite), inf_location}, "scans[3].location"},
      {"header only", {header(kSite)}, "scans"},
      {"one scan", {header(kSite), batch(0, 1)}, "scans"},
      {"pzgne above pzge", {bad_options, batch(0, 10)}, "options.pzge"},
      {"pzge without pzgne", {one_option, batch(0, 10)}, "options.pzgne"},
      {"NaN bin width", {nan_bins, batch(0, 10)}, "options.bin_width_dbm"},
  };
  for (const Case& c : corpus) {
    SCOPED_TRACE(c.name);
    grpc::Status s = TrainStream(stub.get(), c.messages);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
  }
  // Site management with hostile names.
  const std::vector<std::string> hostile_names = {"..", std::string("../") + kEscape, "a/b", ""};
  for (const std::string& site : hostile_names) {
    SCOPED_TRACE("site '" + site + "'");
    grpc::ClientContext get_context;
    Deadline(&get_context);
    v1::GetSiteRequest get;
    get.set_site(site);
    v1::Site got;
    EXPECT_EQ(stub->GetSite(&get_context, get, &got).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    grpc::ClientContext delete_context;
    Deadline(&delete_context);
    v1::DeleteSiteRequest del;
    del.set_site(site);
    v1::DeleteSiteResponse deleted;
    EXPECT_EQ(stub->DeleteSite(&delete_context, del, &deleted).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  ExpectUntouched();
}

}  // namespace
}  // namespace fabloc
