// Tests of TlsConfig with throwaway certificates made by the openssl command at test time, and real
// TLS connections to a gRPC server and an httplib server built from the checked material.
#include "server/tls_config.h"

// Debian's cpp-httplib is a compiled library built with OpenSSL; every includer must agree.
#ifndef CPPHTTPLIB_OPENSSL_SUPPORT
#define CPPHTTPLIB_OPENSSL_SUPPORT
#endif

#include <httplib.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "tests/testing/throwaway_tls.h"

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class TlsConfigTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char pattern[] = "/tmp/fabloc-tls-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = new std::string(pattern);
    const std::string d = *dir_;
    // server.* : the server's self-signed certificate (also its own CA, for the client to trust).
    // other.* : a second, unrelated pair (mismatched key, untrusted CA).
    // client.* : the client's self-signed certificate, trusted by the server in mutual TLS.
    for (const std::string name : {"server", "other", "client"}) {
      ASSERT_TRUE(testing::MakeSelfSignedCertificate(d, name)) << name;
    }
    const std::string enc = "openssl genpkey -algorithm RSA -pkeyopt rsa_keygen_bits:2048 -aes256 "
                            "-pass pass:secret -out " + d + "/encrypted.key 2>/dev/null";
    ASSERT_EQ(std::system(enc.c_str()), 0) << enc;
    std::ofstream(d + "/garbage.pem") << "this is not a certificate\n";
    std::ofstream(d + "/empty.pem");
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }
  static std::string P(const std::string& name) { return *dir_ + "/" + name; }

  static Status LoadError(const TlsOptions& options) {
    auto config = TlsConfig::Load(options);
    EXPECT_FALSE(config.ok()) << "accepted " << options.cert_file << " " << options.key_file;
    return config.ok() ? Status::Ok() : config.status();
  }

  static std::string* dir_;
};

std::string* TlsConfigTest::dir_ = nullptr;

TEST_F(TlsConfigTest, LoadsMatchingCertificateAndKey) {
  auto config = TlsConfig::Load({P("server.crt"), P("server.key"), ""});
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  EXPECT_FALSE(config->mutual());
  EXPECT_EQ(config->cert_file(), P("server.crt"));
  EXPECT_EQ(config->key_file(), P("server.key"));
  EXPECT_THAT(config->description(), HasSubstr("CN=127.0.0.1"));
  EXPECT_THAT(config->description(), ::testing::Not(HasSubstr("PRIVATE")));
  EXPECT_NE(config->GrpcCredentials(), nullptr);

  auto mutual = TlsConfig::Load({P("server.crt"), P("server.key"), P("client.crt")});
  ASSERT_TRUE(mutual.ok()) << mutual.status().ToString();
  EXPECT_TRUE(mutual->mutual());
  EXPECT_THAT(mutual->description(), HasSubstr("mutual TLS"));
}

TEST_F(TlsConfigTest, EnabledMeansAnyFlagGiven) {
  EXPECT_FALSE(TlsOptions{}.enabled());
  EXPECT_TRUE((TlsOptions{"", "k", ""}.enabled()));
  EXPECT_TRUE((TlsOptions{"", "", "ca"}.enabled()));
}

TEST_F(TlsConfigTest, IncompleteOptionsAreRefused) {
  EXPECT_THAT(LoadError({"", P("server.key"), ""}).message(), HasSubstr("--tls-cert is required"));
  EXPECT_THAT(LoadError({P("server.crt"), "", ""}).message(), HasSubstr("--tls-key is required"));
  EXPECT_THAT(LoadError({"", "", P("client.crt")}).message(), HasSubstr("--tls-cert is required"));
}

TEST_F(TlsConfigTest, MissingFileIsNamed) {
  Status s = LoadError({P("nope.crt"), P("server.key"), ""});
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("TLS certificate file " + P("nope.crt") + ": cannot open"));
  s = LoadError({P("server.crt"), P("nope.key"), ""});
  EXPECT_THAT(s.message(), HasSubstr("TLS key file " + P("nope.key") + ": cannot open"));
  s = LoadError({P("server.crt"), P("server.key"), P("nope-ca.crt")});
  EXPECT_THAT(s.message(), HasSubstr("TLS client CA file " + P("nope-ca.crt") + ": cannot open"));
}

TEST_F(TlsConfigTest, NotPemAndEmptyFilesAreRefused) {
  EXPECT_THAT(LoadError({P("garbage.pem"), P("server.key"), ""}).message(),
              HasSubstr(P("garbage.pem") + ": not PEM"));
  EXPECT_THAT(LoadError({P("server.crt"), P("garbage.pem"), ""}).message(),
              HasSubstr("TLS key file " + P("garbage.pem") + ": not PEM"));
  EXPECT_THAT(LoadError({P("empty.pem"), P("server.key"), ""}).message(),
              HasSubstr(P("empty.pem") + ": is empty"));
  EXPECT_THAT(LoadError({P("server.crt"), P("server.key"), P("empty.pem")}).message(),
              HasSubstr("TLS client CA file " + P("empty.pem") + ": is empty"));
  EXPECT_THAT(LoadError({P("server.crt"), P("server.key"), P("server.key")}).message(),
              HasSubstr("TLS client CA file " + P("server.key") + ": holds a private key"));
}

TEST_F(TlsConfigTest, SwappedCertificateAndKeyAreNamed) {
  Status s = LoadError({P("server.key"), P("server.crt"), ""});
  EXPECT_THAT(s.message(), HasSubstr(P("server.key")));
  EXPECT_THAT(s.message(), HasSubstr("swapped"));
}

TEST_F(TlsConfigTest, KeyThatDoesNotMatchCertificateIsRefused) {
  Status s = LoadError({P("server.crt"), P("other.key"), ""});
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("TLS key file " + P("other.key") + ": does not match the certificate in " +
                                     P("server.crt")));
}

TEST_F(TlsConfigTest, EncryptedKeyIsRefused) {
  Status s = LoadError({P("server.crt"), P("encrypted.key"), ""});
  EXPECT_THAT(s.message(), HasSubstr(P("encrypted.key") + ": is encrypted"));
}

// Answers every call on any method by echoing the first message back.
class EchoService : public grpc::CallbackGenericService {
 public:
  grpc::ServerGenericBidiReactor* CreateReactor(grpc::GenericCallbackServerContext*) override {
    class Reactor : public grpc::ServerGenericBidiReactor {
     public:
      Reactor() { StartRead(&message_); }
      void OnReadDone(bool ok) override {
        if (ok) {
          StartWrite(&message_);
        } else {
          Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "no message"));
        }
      }
      void OnWriteDone(bool) override { Finish(grpc::Status::OK); }
      void OnDone() override { delete this; }

     private:
      grpc::ByteBuffer message_;
    };
    return new Reactor;
  }
};

// One unary call over TLS to 127.0.0.1:port trusting `root_pem`. True when "ping" comes back.
bool GrpcEchoWorks(int port, const std::string& root_pem, const std::string& client_key = "",
                   const std::string& client_cert = "") {
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = root_pem;
  ssl.pem_private_key = client_key;
  ssl.pem_cert_chain = client_cert;
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::SslCredentials(ssl));
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(3));
  grpc::Slice ping("ping");
  grpc::ByteBuffer request(&ping, 1);
  grpc::ByteBuffer response;
  std::promise<grpc::Status> done;
  stub.UnaryCall(&context, "/test.Echo/Echo", grpc::StubOptions(), &request, &response,
                 [&done](grpc::Status status) { done.set_value(status); });
  grpc::Status status = done.get_future().get();
  if (!status.ok()) return false;
  std::vector<grpc::Slice> slices;
  response.Dump(&slices);
  std::string bytes;
  for (const grpc::Slice& slice : slices) bytes.append(reinterpret_cast<const char*>(slice.begin()), slice.size());
  return bytes == "ping";
}

class GrpcTlsServer {
 public:
  explicit GrpcTlsServer(const TlsConfig& config) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", config.GrpcCredentials(), &port_);
    builder.RegisterCallbackGenericService(&echo_);
    server_ = builder.BuildAndStart();
  }
  ~GrpcTlsServer() {
    if (server_) server_->Shutdown();
  }
  bool running() const { return server_ != nullptr && port_ > 0; }
  int port() const { return port_; }

 private:
  EchoService echo_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
};

TEST_F(TlsConfigTest, GrpcServerAcceptsTlsClientsThatTrustItsCertificate) {
  auto config = TlsConfig::Load({P("server.crt"), P("server.key"), ""});
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  GrpcTlsServer server(*config);
  ASSERT_TRUE(server.running());
  const int port = server.port();
  EXPECT_TRUE(GrpcEchoWorks(port, ReadAll(P("server.crt"))));
  EXPECT_FALSE(GrpcEchoWorks(port, ReadAll(P("other.crt")))) << "a client trusting another CA connected";
}

TEST_F(TlsConfigTest, GrpcMutualTlsRequiresAClientCertificateFromTheCa) {
  auto config = TlsConfig::Load({P("server.crt"), P("server.key"), P("client.crt")});
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  GrpcTlsServer server(*config);
  ASSERT_TRUE(server.running());
  const int port = server.port();
  const std::string root = ReadAll(P("server.crt"));
  EXPECT_TRUE(GrpcEchoWorks(port, root, ReadAll(P("client.key")), ReadAll(P("client.crt"))));
  EXPECT_FALSE(GrpcEchoWorks(port, root)) << "connected without a client certificate";
  EXPECT_FALSE(GrpcEchoWorks(port, root, ReadAll(P("other.key")), ReadAll(P("other.crt"))))
      << "connected with a client certificate the CA did not sign";
}

// Serves GET /ping over httplib::SSLServer built from `config` on an ephemeral loopback port.
class HttpsServer {
 public:
  explicit HttpsServer(const TlsConfig& config)
      : server_(config.cert_file().c_str(), config.key_file().c_str(),
                config.mutual() ? config.client_ca_file().c_str() : nullptr) {
    server_.Get("/ping", [](const httplib::Request&, httplib::Response& res) {
      res.set_content("pong", "text/plain");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
  }
  ~HttpsServer() {
    server_.stop();
    thread_.join();
  }
  bool valid() { return server_.is_valid() && port_ > 0; }
  int port() const { return port_; }

 private:
  httplib::SSLServer server_;
  int port_ = -1;
  std::thread thread_;
};

TEST_F(TlsConfigTest, HttplibServesTlsFromTheCheckedPaths) {
  auto config = TlsConfig::Load({P("server.crt"), P("server.key"), ""});
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  HttpsServer server(*config);
  ASSERT_TRUE(server.valid());

  httplib::SSLClient client("127.0.0.1", server.port());
  client.set_ca_cert_path(P("server.crt").c_str());
  client.enable_server_certificate_verification(true);
  auto res = client.Get("/ping");
  ASSERT_TRUE(res) << httplib::to_string(res.error());
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->body, "pong");

  httplib::SSLClient untrusting("127.0.0.1", server.port());
  untrusting.set_ca_cert_path(P("other.crt").c_str());
  untrusting.enable_server_certificate_verification(true);
  EXPECT_FALSE(untrusting.Get("/ping")) << "a client trusting another CA got an answer";
}

TEST_F(TlsConfigTest, HttplibMutualTlsRequiresAClientCertificate) {
  auto config = TlsConfig::Load({P("server.crt"), P("server.key"), P("client.crt")});
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  HttpsServer server(*config);
  ASSERT_TRUE(server.valid());

  httplib::SSLClient with_cert("127.0.0.1", server.port(), P("client.crt"), P("client.key"));
  with_cert.set_ca_cert_path(P("server.crt").c_str());
  with_cert.enable_server_certificate_verification(true);
  auto res = with_cert.Get("/ping");
  ASSERT_TRUE(res) << httplib::to_string(res.error());
  EXPECT_EQ(res->status, 200);

  httplib::SSLClient without_cert("127.0.0.1", server.port());
  without_cert.set_ca_cert_path(P("server.crt").c_str());
  without_cert.enable_server_certificate_verification(true);
  EXPECT_FALSE(without_cert.Get("/ping")) << "answered a client without a certificate";

  httplib::SSLClient wrong_cert("127.0.0.1", server.port(), P("other.crt"), P("other.key"));
  wrong_cert.set_ca_cert_path(P("server.crt").c_str());
  wrong_cert.enable_server_certificate_verification(true);
  EXPECT_FALSE(wrong_cert.Get("/ping")) << "answered a client whose certificate the CA did not sign";
}

}  // namespace
}  // namespace fabloc::server
