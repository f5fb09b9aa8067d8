// BSSID spelling: one canonical form for MAC-48 addresses, whatever the source wrote.
//
// Android reports BSSIDs as "aa:bb:cc:00:00:01", iOS tools and many survey files in upper case,
// Windows with '-' separators, some exports with none at all. All of them name the same access
// point, so the vocabulary of a site and every scan it is asked about use one spelling: lower-case
// hex pairs joined by ':'. Names that are not MAC-48 addresses (UJIIndoorLoc's "WAP001") are
// identifiers of their own and are kept exactly as given.
#pragma once

#include <string>
#include <string_view>

namespace fabloc {

// The canonical spelling of `name`: 12 hex digits (either case), in pairs separated all by ':',
// all by '-', or not at all, become "aa:bb:cc:00:00:01"; anything else is returned unchanged.
std::string CanonicalBssid(std::string_view name);

// True when CanonicalBssid(name) would differ from `name` (cheap; no allocation).
bool NeedsCanonicalBssid(std::string_view name);

}  // namespace fabloc
