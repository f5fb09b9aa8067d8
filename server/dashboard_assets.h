// The dashboard's static files (server/dashboard/), compiled into the binary: CMake turns each file
// into bytes of a generated source (server/dashboard/embed_assets.cmake), so the server needs no
// files beside it and the page loads nothing from anywhere but the server.
#pragma once

#include <span>
#include <string_view>

namespace fabloc::server {

struct DashboardAsset {
  std::string_view path;          // the URL path it is served at ("/", "/dashboard/app.js")
  std::string_view content_type;  // with charset
  std::string_view body;
};

// Every asset, in the order of server/CMakeLists.txt.
std::span<const DashboardAsset> DashboardAssets();

// The asset served at `path`, or null.
const DashboardAsset* FindDashboardAsset(std::string_view path);

}  // namespace fabloc::server
