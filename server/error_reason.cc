// Error reasons: the list and the fallback to the code name.
#include "server/error_reason.h"

namespace fabloc::server {

std::span<const char* const> ErrorReasons() {
  static constexpr const char* kAll[] = {
      reason::kSiteNotFound,   reason::kNoKnownAccessPoint, reason::kRouteNotFound,
      reason::kSiteNotServing, reason::kSiteTraining,       reason::kSiteDeleting,
      reason::kQueueFull,      reason::kTrainQueueFull,     reason::kStorageFailed,
  };
  return kAll;
}

std::string ReasonOf(const Status& status) {
  return status.reason().empty() ? StatusCodeName(status.code()) : status.reason();
}

}  // namespace fabloc::server
