// TlsConfig: the server's TLS certificate, key and optional client CA, checked before any port opens.
//
// The same material serves both ports. gRPC takes it as ServerCredentials (GrpcCredentials()).
// The HTTP facade builds httplib::SSLServer from the checked paths:
//
//   #define CPPHTTPLIB_OPENSSL_SUPPORT   // before httplib.h; Debian's libcpp-httplib.so is built
//                                        // with it, so EVERY includer needs it (class layouts differ)
//   httplib::SSLServer http(tls.cert_file().c_str(), tls.key_file().c_str(),
//                           tls.mutual() ? tls.client_ca_file().c_str() : nullptr);
//
// With a client CA (mutual TLS) both ports refuse clients that present no certificate signed by it.
// Errors name the file and what is wrong with it: missing, unreadable, not PEM, encrypted key, key
// that does not match the certificate, expired certificate, empty CA bundle.
#pragma once

#include <memory>
#include <string>

#include "core/status.h"

namespace grpc {
class ServerCredentials;
}

namespace fabloc::server {

// Paths as given on the command line (--tls-cert, --tls-key, --tls-client-ca).
struct TlsOptions {
  std::string cert_file;       // PEM certificate chain, leaf first.
  std::string key_file;        // PEM private key of the leaf, unencrypted.
  std::string client_ca_file;  // PEM CA bundle. Set: mutual TLS. Optional.

  // Any TLS flag given. The server then calls TlsConfig::Load, which refuses an incomplete set,
  // so passing only --tls-key cannot end in a plaintext server.
  bool enabled() const { return !cert_file.empty() || !key_file.empty() || !client_ca_file.empty(); }
};

// Checked TLS material. Immutable after Load; thread-safe.
class TlsConfig {
 public:
  // Reads and checks every file in `options`. INVALID_ARGUMENT naming the file on any problem;
  // also when the certificate or the key is missing from `options` (all empty included).
  static StatusOr<TlsConfig> Load(const TlsOptions& options);

  const std::string& cert_file() const { return options_.cert_file; }
  const std::string& key_file() const { return options_.key_file; }
  const std::string& client_ca_file() const { return options_.client_ca_file; }
  bool mutual() const { return !options_.client_ca_file.empty(); }

  // For grpc::ServerBuilder::AddListeningPort. With a client CA:
  // GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY.
  std::shared_ptr<grpc::ServerCredentials> GrpcCredentials() const;

  // One line for the startup log: subject, expiry, mutual or not. Holds no key material.
  const std::string& description() const { return description_; }

 private:
  TlsOptions options_;
  std::string cert_pem_;
  std::string key_pem_;
  std::string client_ca_pem_;
  std::string description_;
};

}  // namespace fabloc::server
