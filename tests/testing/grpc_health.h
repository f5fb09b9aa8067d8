// The standard grpc.health.v1.Health/Check as a test helper. Debian ships no C++ stub for the
// health proto, so the call is made with the generic stub and the two tiny messages are encoded by
// hand: HealthCheckRequest {string service = 1}, HealthCheckResponse {ServingStatus status = 1}.
#pragma once

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <future>
#include <string>
#include <vector>

namespace fabloc::testing {

enum class HealthStatus { kUnknown = 0, kServing = 1, kNotServing = 2, kServiceUnknown = 3, kError = -1 };

// Checks `service` ("" = the whole server) on `channel`. kError when the call itself fails.
inline HealthStatus GrpcHealthCheck(const std::shared_ptr<grpc::Channel>& channel,
                                    const std::string& service = "") {
  std::string request_bytes;
  if (!service.empty()) {
    request_bytes.push_back(0x0a);  // field 1, length-delimited
    request_bytes.push_back(static_cast<char>(service.size()));  // services here are < 128 bytes
    request_bytes += service;
  }
  grpc::Slice slice(request_bytes);
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  std::promise<grpc::Status> done;
  stub.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&done](grpc::Status status) { done.set_value(status); });
  if (!done.get_future().get().ok()) return HealthStatus::kError;
  std::vector<grpc::Slice> slices;
  if (!response.Dump(&slices).ok()) return HealthStatus::kError;
  std::string bytes;
  for (const grpc::Slice& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  if (bytes.empty()) return HealthStatus::kUnknown;  // status 0 is not encoded
  if (bytes.size() != 2 || bytes[0] != 0x08) return HealthStatus::kError;
  return static_cast<HealthStatus>(bytes[1]);
}

}  // namespace fabloc::testing
