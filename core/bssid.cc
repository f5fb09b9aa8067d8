// Canonical MAC-48 BSSID spelling; see bssid.h.
#include "core/bssid.h"

namespace fabloc {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Fills `digits` with the 12 hex digits of a MAC-48 spelling; false when `name` is not one.
bool MacDigits(std::string_view name, char digits[12]) {
  size_t step = 0;  // characters per pair: 2 without separators, 3 with
  char separator = 0;
  if (name.size() == 12) {
    step = 2;
  } else if (name.size() == 17 && (name[2] == ':' || name[2] == '-')) {
    step = 3;
    separator = name[2];
  } else {
    return false;
  }
  for (size_t pair = 0; pair < 6; ++pair) {
    const size_t at = pair * step;
    if (HexValue(name[at]) < 0 || HexValue(name[at + 1]) < 0) return false;
    if (separator != 0 && pair < 5 && name[at + 2] != separator) return false;
    digits[2 * pair] = name[at];
    digits[2 * pair + 1] = name[at + 1];
  }
  return true;
}

char Lower(char c) { return c >= 'A' && c <= 'F' ? static_cast<char>(c - 'A' + 'a') : c; }

}  // namespace

bool NeedsCanonicalBssid(std::string_view name) {
  char digits[12];
  if (!MacDigits(name, digits)) return false;
  if (name.size() != 17 || name[2] != ':') return true;
  for (char c : name) {
    if (c >= 'A' && c <= 'F') return true;
  }
  return false;
}

std::string CanonicalBssid(std::string_view name) {
  char digits[12];
  if (!MacDigits(name, digits)) return std::string(name);
  std::string out;
  out.reserve(17);
  for (size_t i = 0; i < 12; ++i) {
    if (i > 0 && i % 2 == 0) out.push_back(':');
    out.push_back(Lower(digits[i]));
  }
  return out;
}

}  // namespace fabloc
