// TrainingInput: one Train call's site, options and scans, gathered from a stream or an HTTP body.
//
// gRPC delivers a header then batches; HTTP delivers one JSON body or a CSV file. Both feed the
// same object, which converts and checks each batch as it arrives (so no proto copy of a large
// upload is kept) and counts scans across batches, so errors name the scan's place in the whole
// upload ("scans[1204].readings[0].rssi_dbm: ...").
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/scan.h"
#include "core/status.h"
#include "fabloc/v1/localizer.pb.h"

namespace fabloc::server {

inline constexpr size_t kMaxTrainingScans = 2'000'000;

// Not thread-safe.
class TrainingInput {
 public:
  // Sets the site and options. Errors: INVALID_ARGUMENT for a bad site name, or when a header was
  // already set (a stream carries one header).
  Status SetHeader(std::string_view site, const v1::TrainOptions& options);

  // One message of a Train stream: the first must carry header.site; later ones must carry no
  // header (or an identical site).
  Status AddMessage(const v1::TrainRequest& message);

  Status AddScans(const google::protobuf::RepeatedPtrField<v1::LabelledScan>& scans);
  // Scans parsed elsewhere (the CSV loader checks its own input).
  Status AddScans(std::vector<LabelledScan> scans);

  bool has_header() const { return has_header_; }
  const std::string& site() const { return site_; }
  const v1::TrainOptions& options() const { return options_; }
  v1::TrainOptions* mutable_options() { return &options_; }
  std::vector<LabelledScan>& scans() { return scans_; }
  size_t messages() const { return messages_; }

 private:
  Status CheckSize(size_t adding) const;

  bool has_header_ = false;
  std::string site_;
  v1::TrainOptions options_;
  std::vector<LabelledScan> scans_;
  size_t messages_ = 0;
};

}  // namespace fabloc::server
