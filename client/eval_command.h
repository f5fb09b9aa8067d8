// `fabloc eval`: train on a CSV, localize every scan of another CSV, print the paper's metrics.
//
// Offline: it uses the core engine directly and needs no server.
#pragma once

namespace CLI {
class App;
}

namespace fabloc::cli {

// Adds the `eval` subcommand to `app`. When it runs, its exit code is stored in `exit_code`.
void RegisterEvalCommand(CLI::App& app, int& exit_code);

}  // namespace fabloc::cli
