// `fabloc`: the command line of the fabloc WiFi localizer. Offline evaluation (`eval`) and the
// server's client (`localize`, `train`, `sites`, `bench`). Exit codes: see client/cli_context.h.
#include <CLI/CLI.hpp>

#include "client/bench_command.h"
#include "client/cli_context.h"
#include "client/eval_command.h"
#include "client/localize_command.h"
#include "client/sites_command.h"
#include "client/train_command.h"

int main(int argc, char** argv) {
  CLI::App app{"fabloc: WiFi indoor localization with FAB-MAP (offline eval and server client)",
               "fabloc"};
  app.require_subcommand(1);
  fabloc::cli::GlobalOptions global;
  fabloc::cli::AddGlobalOptions(app, &global);

  int exit_code = fabloc::cli::kExitOk;
  fabloc::cli::RegisterEvalCommand(app, exit_code);
  fabloc::cli::RegisterLocalizeCommand(app, global, exit_code);
  fabloc::cli::RegisterTrainCommand(app, global, exit_code);
  fabloc::cli::RegisterSitesCommand(app, global, exit_code);
  fabloc::cli::RegisterBenchCommand(app, global, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? fabloc::cli::kExitOk : fabloc::cli::kExitUsage;
  }
  return exit_code;
}
