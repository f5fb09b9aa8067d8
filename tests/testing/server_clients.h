// The project's own clients pointed at a ServerProcess, with timeouts generous enough for a loaded
// machine (a Train call may take minutes there).
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "client/client.h"
#include "tests/testing/server_process.h"

namespace fabloc::testing {

// A client of `server` over `protocol`, sending `token` when set; null (after a test failure)
// when the client cannot be made.
inline std::unique_ptr<client::Client> ClientFor(const ServerProcess& server,
                                                 client::Protocol protocol = client::Protocol::kGrpc,
                                                 const std::string& token = "") {
  client::ClientOptions options;
  options.address = protocol == client::Protocol::kGrpc ? server.grpc_target() : server.http_base();
  options.token = token;
  options.timeout = std::chrono::seconds(60);
  options.train_timeout = std::chrono::minutes(10);
  auto c = client::NewClient(protocol, options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(c).value() : nullptr;
}

}  // namespace fabloc::testing
