// Authentication and TLS of the real server, over both protocols, with real clients.
//
// ApiKeyTest: a server with --api-keys. Missing or unknown keys are 401 / UNAUTHENTICATED, a key
// without the scope or the site is 403 / PERMISSION_DENIED, an admin key may localize, and a
// changed key file takes effect on SIGHUP without a restart (a broken one keeps the old keys).
// No token ever appears in an answer or in the log.
// TlsTest: TLS on both ports with a throwaway certificate made by openssl; plaintext and
// untrusting clients are refused; with --tls-client-ca only clients with a certificate get in.
#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "client/client.h"
#include "client/proto_convert.h"
#include "fabloc/v1/localizer.grpc.pb.h"
#include "tests/testing/api_keys.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_clients.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"
#include "tests/testing/throwaway_tls.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using testing::HttpAnswer;
using testing::HttpCall;
using testing::HttpCallOptions;
using testing::KeyJson;

constexpr char kSite[] = "campus";
constexpr char kOtherSite[] = "annex";
// Tokens (what clients hold); the key file stores only their SHA-256.
constexpr char kPhoneToken[] = "phone-token-3f9a1c";        // localize, campus only
constexpr char kAnnexToken[] = "annex-token-77b2e0";        // localize, annex only
constexpr char kOpsToken[] = "ops-token-c4d5e6";            // admin, every site
constexpr char kCampusAdminToken[] = "campus-admin-9e8d7c";  // admin, campus only
constexpr char kRotatedToken[] = "rotated-token-0a1b2c";    // added by the reload

testing::ServerProcessOptions Args(std::vector<std::string> args, bool wait_ready = true) {
  testing::ServerProcessOptions options;
  options.args = std::move(args);
  options.wait_ready = wait_ready;
  return options;
}

std::vector<LabelledScan> SmallSite() {
  return testing::MakeSyntheticSite({.buildings = 1, .floors = 1, .aps_per_floor = 6,
                                     .locations_per_floor = 6, .scans_per_location = 3,
                                     .users = 3, .seed = 5});
}

client::TrainCall FixedTraining(const std::string& site) {
  client::TrainCall call;
  call.site = site;
  call.options.set_pzge(0.3135);
  call.options.set_pzgne(0.0004);
  return call;
}

std::string LocalizeJson(const LabelledScan& scan) {
  std::string out = R"({"readings": [)";
  for (size_t i = 0; i < scan.readings.size(); ++i) {
    out += (i ? "," : "") + std::string(R"({"bssid": ")") + scan.readings[i].bssid +
           R"(", "rssiDbm": )" + std::to_string(scan.readings[i].rssi_dbm) + "}";
  }
  return out + "]}";
}

class ApiKeyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::ScopedTempDir("fabloc-auth-it");
    keys_ = new std::string(dir_->path() + "/keys.json");
    testing::WriteKeyFile(*keys_, InitialKeys());
    server_ = testing::ServerProcess::Start(Args({"--api-keys", *keys_, "--threads", "2"})).release();
    ASSERT_NE(server_, nullptr);
    scans_ = new std::vector<LabelledScan>(SmallSite());
    for (const char* site : {kSite, kOtherSite}) {
      auto trained = Client(client::Protocol::kGrpc, kOpsToken)->Train(FixedTraining(site), *scans_);
      ASSERT_TRUE(trained.ok()) << trained.status().ToString() << "\n" << server_->Log();
    }
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
    delete scans_;
    delete keys_;
    delete dir_;
  }
  void SetUp() override { ASSERT_NE(server_, nullptr); }

  static std::vector<std::string> InitialKeys() {
    return {KeyJson("phone", kPhoneToken, "localize", R"(["campus"])"),
            KeyJson("annex-app", kAnnexToken, "localize", R"(["annex"])"),
            KeyJson("ops", kOpsToken, "admin", R"(["*"])"),
            KeyJson("campus-admin", kCampusAdminToken, "admin", R"(["campus"])")};
  }

  static std::unique_ptr<client::Client> Client(client::Protocol protocol, const std::string& token) {
    return testing::ClientFor(*server_, protocol, token);
  }

  static Status Localize(client::Protocol protocol, const std::string& token, const std::string& site) {
    v1::LocalizeRequest request;
    request.set_site(site);
    for (const Reading& r : (*scans_)[4].readings) client::ToProto(r, request.add_readings());
    return Client(protocol, token)->Localize(request).status();
  }
  static Status Train(client::Protocol protocol, const std::string& token, const std::string& site) {
    return Client(protocol, token)->Train(FixedTraining(site), *scans_).status();
  }

  // The raw HTTP answer of a localize call with `authorization` as the header.
  static HttpAnswer RawLocalize(const std::string& authorization) {
    HttpCallOptions options;
    options.authorization = authorization;
    return HttpCall(server_->http_base(), "POST", std::string("/v1/sites/") + kSite + ":localize",
                    LocalizeJson((*scans_)[4]), options);
  }

  static testing::ScopedTempDir* dir_;
  static std::string* keys_;
  static testing::ServerProcess* server_;
  static std::vector<LabelledScan>* scans_;
};

testing::ScopedTempDir* ApiKeyTest::dir_ = nullptr;
std::string* ApiKeyTest::keys_ = nullptr;
testing::ServerProcess* ApiKeyTest::server_ = nullptr;
std::vector<LabelledScan>* ApiKeyTest::scans_ = nullptr;

const client::Protocol kBoth[] = {client::Protocol::kGrpc, client::Protocol::kHttp};

TEST_F(ApiKeyTest, MissingOrUnknownKeyIsUnauthenticated) {
  for (client::Protocol p : kBoth) {
    SCOPED_TRACE(client::ProtocolName(p));
    for (const std::string token : {"", "not-a-key", "phone-token-3f9a1d"}) {
      SCOPED_TRACE("token '" + token + "'");
      Status s = Localize(p, token, kSite);
      EXPECT_EQ(s.code(), StatusCode::kUnauthenticated) << s.ToString();
      EXPECT_THAT(s.message(), Not(HasSubstr("not-a-key")));
      EXPECT_EQ(Client(p, token)->ListSites().status().code(), StatusCode::kUnauthenticated);
      EXPECT_EQ(Train(p, token, kSite).code(), StatusCode::kUnauthenticated);
    }
  }
  // The raw answers: 401 with a JSON error body, whatever shape the header has.
  const std::vector<std::string> headers = {
      "", "Bearer", "Bearer ", "bearer phone-token-3f9a1c-x", std::string("Basic ") + kPhoneToken,
      kPhoneToken, "Bearer " + std::string(4000, 'k')};
  for (const std::string& header : headers) {
    SCOPED_TRACE("Authorization: " + header.substr(0, 40));
    const HttpAnswer a = RawLocalize(header);
    EXPECT_EQ(a.status, 401) << a;
    EXPECT_EQ(a.error_code, "UNAUTHENTICATED") << a;
  }
  // A header beyond httplib's line limit is refused before authentication, still as JSON.
  const HttpAnswer huge = RawLocalize("Bearer " + std::string(10000, 'k'));
  EXPECT_THAT(huge.status, ::testing::AnyOf(400, 401, 431)) << huge;
  EXPECT_TRUE(huge.error_body) << huge;
}

TEST_F(ApiKeyTest, KeysWithoutTheScopeOrTheSiteArePermissionDenied) {
  for (client::Protocol p : kBoth) {
    SCOPED_TRACE(client::ProtocolName(p));
    EXPECT_TRUE(Localize(p, kPhoneToken, kSite).ok());
    EXPECT_EQ(Localize(p, kPhoneToken, kOtherSite).code(), StatusCode::kPermissionDenied);
    EXPECT_EQ(Localize(p, kAnnexToken, kSite).code(), StatusCode::kPermissionDenied);
    EXPECT_TRUE(Localize(p, kAnnexToken, kOtherSite).ok());
    Status train = Train(p, kPhoneToken, kSite);
    EXPECT_EQ(train.code(), StatusCode::kPermissionDenied) << train.ToString();
    EXPECT_THAT(train.message(), HasSubstr("phone")) << "names the key, never the token";
    EXPECT_THAT(train.message(), Not(HasSubstr(kPhoneToken)));
    EXPECT_EQ(Client(p, kPhoneToken)->DeleteSite(kSite).code(), StatusCode::kPermissionDenied);
    EXPECT_EQ(Train(p, kCampusAdminToken, kOtherSite).code(), StatusCode::kPermissionDenied);
    EXPECT_EQ(Client(p, kCampusAdminToken)->DeleteSite(kOtherSite).code(),
              StatusCode::kPermissionDenied);
    EXPECT_TRUE(Client(p, kPhoneToken)->ListSites().ok()) << "listing needs any valid key";
  }
  HttpCallOptions phone;
  phone.authorization = std::string("Bearer ") + kPhoneToken;
  HttpAnswer a = HttpCall(server_->http_base(), "DELETE", std::string("/v1/sites/") + kSite, "", phone);
  EXPECT_EQ(a.status, 403) << a;
  EXPECT_EQ(a.error_code, "PERMISSION_DENIED") << a;
  EXPECT_TRUE(Client(client::Protocol::kGrpc, kOpsToken)->GetSite(kSite).ok()) << "still there";
}

TEST_F(ApiKeyTest, AdminKeysMayLocalizeAndTrain) {
  for (client::Protocol p : kBoth) {
    SCOPED_TRACE(client::ProtocolName(p));
    EXPECT_TRUE(Localize(p, kOpsToken, kSite).ok());
    EXPECT_TRUE(Localize(p, kOpsToken, kOtherSite).ok());
    EXPECT_TRUE(Localize(p, kCampusAdminToken, kSite).ok());
    Status trained = Train(p, kCampusAdminToken, kSite);
    EXPECT_TRUE(trained.ok()) << trained.ToString();
  }
}

TEST_F(ApiKeyTest, HealthEndpointsNeedNoKey) {
  EXPECT_EQ(HttpCall(server_->http_base(), "GET", "/healthz").status, 200);
  EXPECT_EQ(HttpCall(server_->http_base(), "GET", "/readyz").status, 200);
}

TEST_F(ApiKeyTest, SighupReloadsTheKeyFileWithoutRestart) {
  const pid_t pid = server_->pid();
  ASSERT_TRUE(Localize(client::Protocol::kHttp, kPhoneToken, kSite).ok());
  std::vector<std::string> keys = InitialKeys();
  keys[0] = KeyJson("rotated", kRotatedToken, "localize", R"(["campus"])");  // phone's key revoked
  testing::WriteKeyFile(*keys_, keys);
  ASSERT_EQ(kill(pid, SIGHUP), 0);
  auto reloaded = [&] {
    return Localize(client::Protocol::kGrpc, kRotatedToken, kSite).ok() &&
           Localize(client::Protocol::kHttp, kRotatedToken, kSite).ok();
  };
  ASSERT_TRUE(testing::WaitFor(reloaded, std::chrono::seconds(60))) << server_->Log();
  for (client::Protocol p : kBoth) {
    EXPECT_EQ(Localize(p, kPhoneToken, kSite).code(), StatusCode::kUnauthenticated)
        << "a revoked key stops working at once";
    EXPECT_TRUE(Localize(p, kOpsToken, kSite).ok()) << "untouched keys keep working";
  }

  // A broken file on reload: the keys in force stay in force and the server stays up.
  testing::WriteFileAtomically(*keys_, "{\"keys\": [ {\"name\": \"half");
  ASSERT_EQ(kill(pid, SIGHUP), 0);
  ASSERT_TRUE(testing::WaitFor([&] { return server_->Log().find("in force") != std::string::npos; },
                               std::chrono::seconds(60)))
      << "the refused reload is logged\n" << server_->Log();
  EXPECT_TRUE(Localize(client::Protocol::kGrpc, kRotatedToken, kSite).ok());
  EXPECT_FALSE(server_->Exited());
  EXPECT_EQ(server_->pid(), pid);

  testing::WriteKeyFile(*keys_, InitialKeys());
  ASSERT_EQ(kill(pid, SIGHUP), 0);
  ASSERT_TRUE(testing::WaitFor([&] { return Localize(client::Protocol::kHttp, kPhoneToken, kSite).ok(); },
                               std::chrono::seconds(60)));
}

TEST_F(ApiKeyTest, TokensNeverReachTheLog) {
  EXPECT_TRUE(Localize(client::Protocol::kHttp, kPhoneToken, kSite).ok());
  EXPECT_FALSE(Localize(client::Protocol::kGrpc, "Bearer-secret-attempt-5d4c", kSite).ok());
  const std::string log = server_->Log();
  for (const char* token : {kPhoneToken, kAnnexToken, kOpsToken, kCampusAdminToken, kRotatedToken,
                            "Bearer-secret-attempt-5d4c"}) {
    EXPECT_THAT(log, Not(HasSubstr(token)));
  }
}

// --- TLS ---------------------------------------------------------------------------------------

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::ScopedTempDir("fabloc-tls-it");
    for (const char* name : {"server", "client", "stranger"}) {
      ASSERT_TRUE(testing::MakeSelfSignedCertificate(dir_->path(), name)) << name;
    }
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string P(const std::string& name) { return dir_->path() + "/" + name; }
  static std::string ReadFile(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  // ListSites over gRPC with the given credentials.
  static grpc::Status GrpcList(const testing::ServerProcess& server,
                               std::shared_ptr<grpc::ChannelCredentials> credentials) {
    auto stub = v1::Localizer::NewStub(grpc::CreateChannel(server.grpc_target(), credentials));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::ListSitesResponse response;
    return stub->ListSites(&context, v1::ListSitesRequest(), &response);
  }
  static std::shared_ptr<grpc::ChannelCredentials> Trusting(const std::string& ca,
                                                            const std::string& client = "") {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = ReadFile(P(ca + ".crt"));
    if (!client.empty()) {
      ssl.pem_cert_chain = ReadFile(P(client + ".crt"));
      ssl.pem_private_key = ReadFile(P(client + ".key"));
    }
    return grpc::SslCredentials(ssl);
  }
  static std::string HttpsBase(const testing::ServerProcess& server) {
    return "https://127.0.0.1:" + std::to_string(server.http_port());
  }

  static testing::ScopedTempDir* dir_;
};

testing::ScopedTempDir* TlsTest::dir_ = nullptr;

TEST_F(TlsTest, BothPortsServeTlsAndRefusePlaintext) {
  auto server = testing::ServerProcess::Start(
      Args({"--tls-cert", P("server.crt"), "--tls-key", P("server.key")}));
  ASSERT_NE(server, nullptr);

  // The project's own clients, TLS on, trusting the throwaway certificate; a site round trip.
  const std::vector<LabelledScan> scans = SmallSite();
  for (client::Protocol p : kBoth) {
    SCOPED_TRACE(client::ProtocolName(p));
    client::ClientOptions options;
    options.address = p == client::Protocol::kGrpc ? server->grpc_target() : HttpsBase(*server);
    options.tls = true;
    options.tls_ca_file = P("server.crt");
    options.timeout = std::chrono::seconds(60);
    auto c = client::NewClient(p, options);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    auto trained = (*c)->Train(FixedTraining(kSite), scans);
    ASSERT_TRUE(trained.ok()) << trained.status().ToString() << "\n" << server->Log();
    v1::LocalizeRequest request;
    request.set_site(kSite);
    for (const Reading& r : scans[2].readings) client::ToProto(r, request.add_readings());
    auto answer = (*c)->Localize(request);
    ASSERT_TRUE(answer.ok()) << answer.status().ToString();
    EXPECT_EQ(answer->site(), kSite);
  }

  EXPECT_TRUE(GrpcList(*server, Trusting("server")).ok());
  EXPECT_FALSE(GrpcList(*server, grpc::InsecureChannelCredentials()).ok()) << "plaintext refused";
  EXPECT_FALSE(GrpcList(*server, Trusting("stranger")).ok()) << "a client that does not trust it";

  HttpCallOptions trusting;
  trusting.ca_file = P("server.crt");
  EXPECT_EQ(HttpCall(HttpsBase(*server), "GET", "/healthz", "", trusting).status, 200);
  EXPECT_EQ(HttpCall(HttpsBase(*server), "GET", "/v1/sites", "", trusting).status, 200);
  HttpCallOptions untrusting;
  untrusting.ca_file = P("stranger.crt");
  const HttpAnswer refused = HttpCall(HttpsBase(*server), "GET", "/healthz", "", untrusting);
  EXPECT_EQ(refused.status, 0) << "certificate verification must fail: " << refused;
  const HttpAnswer plain = HttpCall(server->http_base(), "GET", "/healthz");
  EXPECT_NE(plain.status, 200) << "plaintext HTTP on the TLS port: " << plain;
  EXPECT_FALSE(server->Exited());
  EXPECT_THAT(server->Log(), Not(HasSubstr("PRIVATE KEY")));
}

TEST_F(TlsTest, MutualTlsAdmitsOnlyClientsWithACertificateFromTheCa) {
  auto server = testing::ServerProcess::Start(Args({"--tls-cert", P("server.crt"), "--tls-key",
                                                    P("server.key"), "--tls-client-ca",
                                                    P("client.crt")}));
  ASSERT_NE(server, nullptr);
  grpc::Status with_cert = GrpcList(*server, Trusting("server", "client"));
  EXPECT_TRUE(with_cert.ok()) << with_cert.error_message() << "\n" << server->Log();
  EXPECT_FALSE(GrpcList(*server, Trusting("server")).ok()) << "no client certificate";
  EXPECT_FALSE(GrpcList(*server, Trusting("server", "stranger")).ok()) << "certificate from another CA";

  HttpCallOptions options;
  options.ca_file = P("server.crt");
  options.client_cert_file = P("client.crt");
  options.client_key_file = P("client.key");
  const HttpAnswer admitted = HttpCall(HttpsBase(*server), "GET", "/v1/sites", "", options);
  EXPECT_EQ(admitted.status, 200) << admitted;
  options.client_cert_file = P("stranger.crt");
  options.client_key_file = P("stranger.key");
  EXPECT_EQ(HttpCall(HttpsBase(*server), "GET", "/v1/sites", "", options).status, 0);
  options.client_cert_file.clear();
  options.client_key_file.clear();
  EXPECT_EQ(HttpCall(HttpsBase(*server), "GET", "/v1/sites", "", options).status, 0);
  EXPECT_FALSE(server->Exited());
}

TEST_F(TlsTest, IncompleteOrBrokenTlsMaterialStopsTheStart) {
  std::ofstream(P("garbage.pem")) << "not a certificate\n";
  struct Case {
    std::vector<std::string> args;
    std::string named;  // what the log line must name
  };
  const std::vector<Case> bad = {
      {{"--tls-key", P("server.key")}, "--tls-cert is required"},
      {{"--tls-cert", P("server.crt")}, "--tls-key is required"},
      {{"--tls-cert", P("server.crt"), "--tls-key", P("client.key")}, P("client.key")},
      {{"--tls-cert", P("garbage.pem"), "--tls-key", P("server.key")}, P("garbage.pem")},
      {{"--tls-cert", P("server.crt"), "--tls-key", P("server.key"), "--tls-client-ca",
        P("missing.pem")},
       P("missing.pem")},
  };
  for (const Case& c : bad) {
    SCOPED_TRACE(c.named);
    auto server = testing::ServerProcess::Start(Args(c.args, /*wait_ready=*/false));
    ASSERT_NE(server, nullptr);
    ASSERT_TRUE(testing::WaitFor([&] { return server->Exited(); }, std::chrono::seconds(60)))
        << "a server with broken TLS material must not start\n" << server->Log();
    EXPECT_NE(server->Stop(), 0);
    EXPECT_THAT(server->Log(), HasSubstr(c.named));
  }
}

}  // namespace
}  // namespace fabloc
