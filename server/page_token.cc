// Page tokens: base64url of "p1:<version>:<offset>"; see page_token.h.
#include "server/page_token.h"

#include <charconv>

#include "core/base64url.h"

namespace fabloc::server {
namespace {

constexpr std::string_view kPrefix = "p1:";

}  // namespace

std::string EncodePageToken(std::string_view version, uint32_t offset) {
  return Base64UrlEncode(std::string(kPrefix) + std::string(version) + ":" + std::to_string(offset));
}

StatusOr<uint32_t> DecodePageToken(std::string_view token, std::string_view version, uint32_t size,
                                   std::string_view field) {
  const std::string name(field);
  const std::string shown(token.substr(0, 64));
  std::string decoded;
  const size_t colon = [&] {
    if (token.size() > 256 || !Base64UrlDecode(token, &decoded) || decoded.rfind(kPrefix, 0) != 0) {
      return std::string::npos;
    }
    return decoded.rfind(':');
  }();
  if (colon == std::string::npos || colon < kPrefix.size()) {
    return Status::InvalidArgument(name + ": '" + shown + "' is not a page token of this listing");
  }
  const std::string_view token_version = std::string_view(decoded).substr(kPrefix.size(), colon - kPrefix.size());
  const std::string_view digits = std::string_view(decoded).substr(colon + 1);
  uint32_t offset = 0;
  auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), offset);
  if (ec != std::errc() || end != digits.data() + digits.size() || digits.empty()) {
    return Status::InvalidArgument(name + ": '" + shown + "' is not a page token of this listing");
  }
  if (token_version != version) {
    return Status::InvalidArgument(name + ": the token belongs to model version '" + std::string(token_version) +
                                   "', the site now serves '" + std::string(version) +
                                   "'; list again from the first page");
  }
  if (offset > size) {
    return Status::InvalidArgument(name + ": '" + shown + "' points past the end of the listing");
  }
  return offset;
}

}  // namespace fabloc::server
