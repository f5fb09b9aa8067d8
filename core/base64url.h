// Unpadded base64url (RFC 4648 section 5): the text form of the opaque tokens the API hands out
// (track tokens, page tokens), safe in JSON strings, URLs and shell arguments as they are.
#pragma once

#include <string>
#include <string_view>

namespace fabloc {

// `bytes` as base64url without '=' padding.
std::string Base64UrlEncode(std::string_view bytes);

// The bytes of `text` into `out` (cleared first). False for a character outside the alphabet, or
// a last character whose unused low bits are not zero, so that every byte string has exactly one
// accepted spelling and an edited token never decodes to the same bytes.
bool Base64UrlDecode(std::string_view text, std::string* out);

}  // namespace fabloc
