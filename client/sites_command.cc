// `fabloc sites` (a table of every site), `fabloc sites show S` (one site's facts),
// `fabloc sites delete S`.
#include "client/sites_command.h"

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

namespace fabloc::cli {

namespace {

const char* StateName(fabloc::v1::Site::State state) {
  switch (state) {
    case fabloc::v1::Site::SERVING: return "serving";
    case fabloc::v1::Site::TRAINING: return "training";
    case fabloc::v1::Site::FAILED: return "failed";
    default: return "unknown";
  }
}

void PrintTable(const fabloc::v1::ListSitesResponse& sites, const std::string& address) {
  if (sites.sites().empty()) {
    std::printf("no sites on %s\n", address.c_str());
    return;
  }
  std::printf("%-24s %-9s %-24s %7s %6s  %s\n", "NAME", "STATE", "MODEL", "PLACES", "APS",
              "TRAINED AT");
  for (const fabloc::v1::Site& site : sites.sites()) {
    std::printf("%-24s %-9s %-24s %7u %6u  %s%s\n", site.name().c_str(), StateName(site.state()),
                site.model_version().c_str(), site.places(), site.access_points(),
                site.trained_at().c_str(), site.retraining() ? "  (retraining)" : "");
  }
}

void PrintSite(const fabloc::v1::Site& site) {
  std::printf("name           %s\n", site.name().c_str());
  std::printf("state          %s%s\n", StateName(site.state()),
              site.retraining() ? " (retraining)" : "");
  std::printf("model version  %s\n", site.model_version().c_str());
  std::printf("trained at     %s\n", site.trained_at().c_str());
  std::printf("places         %u\n", site.places());
  std::printf("access points  %u\n", site.access_points());
  std::printf("features       %u\n", site.features());
  std::printf("pzge / pzgne   %.6g / %.6g\n", site.pzge(), site.pzgne());
  std::printf("bin width      %.4g dBm\n", site.bin_width_dbm());
  std::printf("memory         %.1f MiB\n", site.memory_bytes() / (1024.0 * 1024.0));
  if (!site.error().empty()) std::printf("error          %s\n", site.error().c_str());
}

int List(const GlobalOptions& global) {
  std::unique_ptr<client::Client> client;
  if (int code = Connect(global, &client); code != kExitOk) return code;
  StatusOr<fabloc::v1::ListSitesResponse> sites = client->ListSites();
  if (!sites.ok()) return Fail(sites.status());
  return PrintAnswer(global, *sites, [&client](const fabloc::v1::ListSitesResponse& all) {
    PrintTable(all, client->address());
  });
}

int Show(const GlobalOptions& global, const std::string& name) {
  std::unique_ptr<client::Client> client;
  if (int code = Connect(global, &client); code != kExitOk) return code;
  StatusOr<fabloc::v1::Site> site = client->GetSite(name);
  if (!site.ok()) return Fail(site.status());
  return PrintAnswer(global, *site, PrintSite);
}

int Delete(const GlobalOptions& global, const std::string& name) {
  std::unique_ptr<client::Client> client;
  if (int code = Connect(global, &client); code != kExitOk) return code;
  Status status = client->DeleteSite(name);
  if (!status.ok()) return Fail(status);
  if (global.json) {
    std::cout << nlohmann::json{{"deleted", name}}.dump() << "\n";
  } else {
    std::printf("deleted site %s\n", name.c_str());
  }
  return kExitOk;
}

}  // namespace

void RegisterSitesCommand(CLI::App& app, const GlobalOptions& global, int& exit_code) {
  CLI::App* sites = app.add_subcommand("sites", "List the server's sites (or show / delete one)");
  sites->require_subcommand(0, 1);

  auto show_name = std::make_shared<std::string>();
  CLI::App* show = sites->add_subcommand("show", "Show one site's model facts");
  show->add_option("site", *show_name, "Site name")->required();
  show->callback([&global, &exit_code, show_name] { exit_code = Show(global, *show_name); });

  auto delete_name = std::make_shared<std::string>();
  CLI::App* remove = sites->add_subcommand("delete", "Delete a site and its stored model");
  remove->add_option("site", *delete_name, "Site name")->required();
  remove->callback([&global, &exit_code, delete_name] { exit_code = Delete(global, *delete_name); });

  sites->callback([&global, &exit_code, show, remove] {
    if (show->parsed() || remove->parsed()) return;
    exit_code = List(global);
  });
}

}  // namespace fabloc::cli
