// `fabloc sites`: list a server's sites; `fabloc sites show S`; `fabloc sites delete S`.
#pragma once

#include "client/cli_context.h"

namespace fabloc::cli {

// Adds the `sites` subcommand (and its `show` and `delete` subcommands) to `app`. When one runs,
// its exit code is stored in `exit_code`.
void RegisterSitesCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);

}  // namespace fabloc::cli
