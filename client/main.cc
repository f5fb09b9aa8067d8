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
  app.footer(
      "Exit codes:\n"
      "  0  success\n"
      "  1  the server refused the request, or a bench run had failed requests\n"
      "  2  usage: bad option or argument, malformed BSSID=RSSI, unreadable input file\n"
      "  3  not found: the site does not exist\n"
      "  4  unavailable: the server could not be reached or did not answer in time\n"
      "\n"
      "Server address: --grpc HOST:PORT, --http HOST:PORT, or --server URL (http[s]:// for HTTP,\n"
      "[grpc[s]://]HOST:PORT for gRPC); default $FABLOC_SERVER, else gRPC on 127.0.0.1:50051.");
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
