// Authenticator: API keys (bearer tokens) with scopes and per-site grants, read from a JSON file.
//
// The file (--api-keys FILE) holds no token in clear, only each token's SHA-256:
//
//   {"keys": [{"name": "lobby-app", "sha256": "<64 hex digits>", "scope": "localize", "sites": ["*"]},
//             {"name": "ops", "sha256": "...", "scope": "admin", "sites": ["campus-a", "campus-b"]}]}
//
// A caller presents "Authorization: Bearer <token>" (HTTP header, or gRPC metadata "authorization").
// The token's SHA-256 is compared in constant time against every key. Tokens are never logged and
// never appear in a Status message; only a key's name does.
//
// How the RPCs map onto Authorize (the server's choice, kept here so both protocols agree):
//   Localize            Authorize(h, Scope::kLocalize, site)
//   ListSites, GetSite  Authorize(h, Scope::kLocalize, "")    any valid key
//   Train, DeleteSite   Authorize(h, Scope::kAdmin, site)
// An admin key may also localize. An empty `site` skips the site check (site-less operation).
//
// Reloading: Reload() re-reads the file; requests in flight keep the key set they started with.
// On SIGHUP the server's signal loop (server_main.cc, sigwait) calls Server::ReloadApiKeys, which
// calls Reload().
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <string_view>

#include "core/status.h"

namespace fabloc::server {

enum class Scope { kLocalize, kAdmin };

// "localize" or "admin".
const char* ScopeName(Scope scope);

// Thread-safe: Authorize may run on any number of threads while another calls Reload.
class Authenticator {
 public:
  // Reads and validates the key file. Errors name the file, the key index and the field:
  // "api key file /etc/fabloc/keys.json: keys[1].sha256: expected 64 hex digits, got 12".
  static StatusOr<std::unique_ptr<Authenticator>> FromFile(const std::string& path);

  // Authentication off (local development): every request is allowed. The server must say so
  // loudly in its log when it uses this.
  static std::unique_ptr<Authenticator> Disabled();

  ~Authenticator();

  // Re-reads the file. On error the keys in force stay in force and the error is returned.
  // OK and a no-op when disabled.
  Status Reload();

  bool enabled() const { return enabled_; }
  const std::string& path() const { return path_; }
  // Number of keys in force (0 when disabled).
  size_t key_count() const;

  // Checks `authorization` (the full header value, "Bearer <token>") for `scope` on `site`.
  // Returns the name of the key that matched, for logging ("anonymous" when disabled).
  // Errors: UNAUTHENTICATED "missing bearer token" (empty or not "Bearer <token>"),
  // UNAUTHENTICATED "unknown API key"; PERMISSION_DENIED naming the key and the site when the key
  // lacks the scope or the site.
  StatusOr<std::string> Authenticate(std::string_view authorization, Scope scope,
                                     std::string_view site) const;

  // Authenticate without the key name.
  Status Authorize(std::string_view authorization, Scope scope, std::string_view site) const;

  struct KeySet;  // defined in auth.cc

 private:
  Authenticator(std::string path, bool enabled, std::shared_ptr<const KeySet> keys);

  // Constant after construction.
  const std::string path_;
  const bool enabled_;
  // Swapped whole by Reload; readers take a reference and never block on a reload.
  std::atomic<std::shared_ptr<const KeySet>> keys_;
};

}  // namespace fabloc::server
