// Error reasons: the stable names, finer than a status code, that every error answer carries
// (HTTP: error.reason of the JSON body; gRPC: a google.rpc.ErrorInfo in the status details).
//
// A client branches on the reason where one code covers several causes: a NOT_FOUND localize is
// either SITE_NOT_FOUND (ask another site) or NO_KNOWN_ACCESS_POINT (the scan is useless here).
// Errors without a finer cause carry their code's name as reason. docs/openapi.yaml lists them all
// (tests/server/openapi_test.cc holds the list equal to kErrorReasons).
#pragma once

#include <span>
#include <string>

#include "core/status.h"

namespace fabloc::server::reason {

inline constexpr const char* kSiteNotFound = "SITE_NOT_FOUND";
inline constexpr const char* kNoKnownAccessPoint = "NO_KNOWN_ACCESS_POINT";
inline constexpr const char* kRouteNotFound = "ROUTE_NOT_FOUND";
inline constexpr const char* kSiteNotServing = "SITE_NOT_SERVING";
inline constexpr const char* kSiteTraining = "SITE_TRAINING";
inline constexpr const char* kSiteDeleting = "SITE_DELETING";
inline constexpr const char* kQueueFull = "QUEUE_FULL";
inline constexpr const char* kTrainQueueFull = "TRAIN_QUEUE_FULL";
inline constexpr const char* kStorageFailed = "STORAGE_FAILED";

}  // namespace fabloc::server::reason

namespace fabloc::server {

// Every finer reason above (the code names are reasons too, for errors without a finer cause).
std::span<const char* const> ErrorReasons();

// The reason an edge reports for `status`: its own, else its code's name ("INVALID_ARGUMENT").
std::string ReasonOf(const Status& status);

}  // namespace fabloc::server
