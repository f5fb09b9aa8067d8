// `fabloc bench`: a closed-loop load generator for Localize over gRPC or HTTP. Prints requests/s,
// latency percentiles and errors by code (or one JSON object with --json).
#pragma once

#include "client/cli_context.h"

namespace fabloc::cli {

// Adds the `bench` subcommand to `app`. When it runs, its exit code is stored in `exit_code`.
void RegisterBenchCommand(CLI::App& app, const GlobalOptions& global, int& exit_code);

}  // namespace fabloc::cli
