// Throwaway TLS material for tests, made by the openssl command at test time: self-signed
// certificates for 127.0.0.1 (each its own CA), valid for one day.
#pragma once

#include <cstdlib>
#include <string>

namespace fabloc::testing {

// Writes `dir`/`name`.crt and `dir`/`name`.key (RSA 2048, unencrypted, CN and SAN 127.0.0.1).
// Returns false when openssl fails.
inline bool MakeSelfSignedCertificate(const std::string& dir, const std::string& name) {
  const std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -subj /CN=127.0.0.1 "
                          "-addext subjectAltName=IP:127.0.0.1 -days 1 -keyout " +
                          dir + "/" + name + ".key -out " + dir + "/" + name + ".crt 2>/dev/null";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace fabloc::testing
