// `fabloc localize`: locate one scan on a server, given as BSSID=RSSI arguments or as a JSON
// LocalizeRequest on stdin.
#pragma once

#include "client/cli_context.h"

namespace fabloc::cli {

// Adds the `localize` subcommand to `app`. When it runs, its exit code is stored in `exit_code`.
void RegisterLocalizeCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);

}  // namespace fabloc::cli
