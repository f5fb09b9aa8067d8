// `fabloc train`: read a UJIIndoorLoc CSV (plain or gzip) and train a site on a server with it,
// streaming the scans over gRPC (or posting them over HTTP), with a progress bar on a terminal.
#pragma once

#include "client/cli_context.h"

namespace fabloc::cli {

// Adds the `train` subcommand to `app`. When it runs, its exit code is stored in `exit_code`.
void RegisterTrainCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);

}  // namespace fabloc::cli
