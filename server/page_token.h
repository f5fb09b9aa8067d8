// Page tokens of the paginated List RPCs (AIP-158): opaque to clients, they name the model version
// a listing started on and where the next page starts, so a token outlives neither a retrain nor
// tampering unnoticed.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "core/status.h"

namespace fabloc::server {

// The token of the page that starts at `offset` of the listing of `version`.
std::string EncodePageToken(std::string_view version, uint32_t offset);

// The offset `token` points at. INVALID_ARGUMENT naming `field` when the token is not one this
// server issued, when it belongs to another model version than `version`, or points past `size`.
StatusOr<uint32_t> DecodePageToken(std::string_view token, std::string_view version, uint32_t size,
                                   std::string_view field);

}  // namespace fabloc::server
