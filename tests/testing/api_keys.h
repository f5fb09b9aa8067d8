// API key files for tests: the SHA-256 of a token, one key's JSON entry, and a whole key file
// written atomically (so a server reloading on SIGHUP never reads half of it).
#pragma once

#include <openssl/evp.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fabloc::testing {

// Lower-case hex SHA-256 of `token`, as the key file stores it.
inline std::string Sha256Hex(const std::string& token) {
  unsigned char digest[32];
  unsigned int length = 0;
  EVP_Digest(token.data(), token.size(), digest, &length, EVP_sha256(), nullptr);
  static const char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < length; ++i) {
    hex += kHex[digest[i] >> 4];
    hex += kHex[digest[i] & 15];
  }
  return hex;
}

// One entry of "keys"; `sites` is JSON (R"(["*"])", R"(["a", "b"])").
inline std::string KeyJson(const std::string& name, const std::string& token,
                           const std::string& scope, const std::string& sites) {
  return R"({"name": ")" + name + R"(", "sha256": ")" + Sha256Hex(token) + R"(", "scope": ")" +
         scope + R"(", "sites": )" + sites + "}";
}

// Replaces `path` with `text` in one rename.
inline void WriteFileAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  std::ofstream(tmp, std::ios::binary) << text;
  std::filesystem::rename(tmp, path);
}

// Writes {"keys": [...]} from KeyJson entries.
inline void WriteKeyFile(const std::string& path, const std::vector<std::string>& keys) {
  std::string text = R"({"keys": [)";
  for (size_t i = 0; i < keys.size(); ++i) text += (i ? ", " : "") + keys[i];
  WriteFileAtomically(path, text + "]}");
}

}  // namespace fabloc::testing
