// TlsConfig: reading the PEM files and checking them with OpenSSL before gRPC or httplib see them.
#include "server/tls_config.h"

#include <grpcpp/security/server_credentials.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

namespace fabloc::server {

namespace {

constexpr size_t kMaxPemBytes = 1 << 20;

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct PkeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
using BioPtr = std::unique_ptr<BIO, BioFree>;
using X509Ptr = std::unique_ptr<X509, X509Free>;
using PkeyPtr = std::unique_ptr<EVP_PKEY, PkeyFree>;

std::string OpenSslError() {
  unsigned long code = ERR_get_error();
  ERR_clear_error();
  if (code == 0) return "no detail from OpenSSL";
  char buffer[256];
  ERR_error_string_n(code, buffer, sizeof buffer);
  return buffer;
}

Status FileError(const std::string& what, const std::string& path, const std::string& problem) {
  return Status::InvalidArgument(what + " " + path + ": " + problem);
}

StatusOr<std::string> ReadPem(const std::string& what, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return FileError(what, path, std::string("cannot open: ") + std::strerror(errno));
  std::string text;
  text.resize(kMaxPemBytes + 1);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) return FileError(what, path, std::string("read error: ") + std::strerror(errno));
  text.resize(static_cast<size_t>(in.gcount()));
  if (text.size() > kMaxPemBytes) return FileError(what, path, "larger than 1 MiB");
  if (text.empty()) return FileError(what, path, "is empty");
  if (text.find("-----BEGIN ") == std::string::npos) {
    return FileError(what, path, "not PEM (no \"-----BEGIN\" line)");
  }
  return text;
}

BioPtr MemoryBio(const std::string& text) {
  return BioPtr(BIO_new_mem_buf(text.data(), static_cast<int>(text.size())));
}

// Every certificate in `pem`, in order.
StatusOr<std::vector<X509Ptr>> ParseCertificates(const std::string& what, const std::string& path,
                                                 const std::string& pem) {
  std::vector<X509Ptr> certs;
  BioPtr bio = MemoryBio(pem);
  for (;;) {
    X509* cert = PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr);
    if (cert == nullptr) break;
    certs.emplace_back(cert);
  }
  const std::string detail = OpenSslError();
  if (certs.empty()) {
    if (pem.find("PRIVATE KEY-----") != std::string::npos) {
      return FileError(what, path, "holds a private key, not a certificate "
                                   "(are --tls-cert and --tls-key swapped?)");
    }
    return FileError(what, path, "holds no PEM certificate (" + detail + ")");
  }
  return certs;
}

int NoPassphrase(char*, int, int, void*) { return -1; }

StatusOr<PkeyPtr> ParsePrivateKey(const std::string& path, const std::string& pem) {
  const std::string what = "TLS key file";
  if (pem.find("ENCRYPTED") != std::string::npos) {
    return FileError(what, path, "is encrypted with a passphrase; give an unencrypted key");
  }
  BioPtr bio = MemoryBio(pem);
  PkeyPtr key(PEM_read_bio_PrivateKey(bio.get(), nullptr, NoPassphrase, nullptr));
  if (!key) {
    const std::string detail = OpenSslError();
    if (pem.find("-----BEGIN CERTIFICATE-----") != std::string::npos) {
      return FileError(what, path, "holds a certificate, not a private key "
                                   "(are --tls-cert and --tls-key swapped?)");
    }
    return FileError(what, path, "holds no PEM private key (" + detail + ")");
  }
  return key;
}

std::string Subject(X509* cert) {
  char buffer[512];
  X509_NAME_oneline(X509_get_subject_name(cert), buffer, sizeof buffer);
  return buffer;
}

std::string TimeText(const ASN1_TIME* time) {
  BioPtr bio(BIO_new(BIO_s_mem()));
  ASN1_TIME_print(bio.get(), time);
  char* data = nullptr;
  long length = BIO_get_mem_data(bio.get(), &data);
  return std::string(data, static_cast<size_t>(length));
}

}  // namespace

StatusOr<TlsConfig> TlsConfig::Load(const TlsOptions& options) {
  if (options.cert_file.empty()) {
    return Status::InvalidArgument("TLS: --tls-cert is required with --tls-key or --tls-client-ca");
  }
  if (options.key_file.empty()) {
    return Status::InvalidArgument("TLS: --tls-key is required with --tls-cert");
  }
  TlsConfig config;
  config.options_ = options;

  auto cert_pem = ReadPem("TLS certificate file", options.cert_file);
  if (!cert_pem.ok()) return cert_pem.status();
  config.cert_pem_ = std::move(cert_pem).value();
  auto certs = ParseCertificates("TLS certificate file", options.cert_file, config.cert_pem_);
  if (!certs.ok()) return certs.status();
  X509* leaf = certs->front().get();
  if (X509_cmp_current_time(X509_get0_notAfter(leaf)) < 0) {
    return FileError("TLS certificate file", options.cert_file,
                     "certificate " + Subject(leaf) + " expired on " + TimeText(X509_get0_notAfter(leaf)));
  }

  auto key_pem = ReadPem("TLS key file", options.key_file);
  if (!key_pem.ok()) return key_pem.status();
  config.key_pem_ = std::move(key_pem).value();
  auto key = ParsePrivateKey(options.key_file, config.key_pem_);
  if (!key.ok()) return key.status();
  if (X509_check_private_key(leaf, key->get()) != 1) {
    ERR_clear_error();
    return FileError("TLS key file", options.key_file,
                     "does not match the certificate in " + options.cert_file);
  }

  size_t ca_count = 0;
  if (!options.client_ca_file.empty()) {
    auto ca_pem = ReadPem("TLS client CA file", options.client_ca_file);
    if (!ca_pem.ok()) return ca_pem.status();
    config.client_ca_pem_ = std::move(ca_pem).value();
    auto cas = ParseCertificates("TLS client CA file", options.client_ca_file, config.client_ca_pem_);
    if (!cas.ok()) return cas.status();
    ca_count = cas->size();
  }

  config.description_ = "TLS certificate " + Subject(leaf) + " (" + options.cert_file + "), valid until " +
                        TimeText(X509_get0_notAfter(leaf)) +
                        (config.mutual() ? ", mutual TLS with " + std::to_string(ca_count) +
                                               " client CA certificate(s) from " + options.client_ca_file
                                         : ", no client certificates");
  return config;
}

std::shared_ptr<grpc::ServerCredentials> TlsConfig::GrpcCredentials() const {
  grpc::SslServerCredentialsOptions ssl(mutual() ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                                                 : GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  ssl.pem_root_certs = client_ca_pem_;
  ssl.pem_key_cert_pairs.push_back({key_pem_, cert_pem_});
  return grpc::SslServerCredentials(ssl);
}

}  // namespace fabloc::server
