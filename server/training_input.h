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

// What trainings may upload. The readings bounds are what keep memory in check: a scan may carry
// up to kMaxReadingsPerScan readings, so a scan count alone would allow terabytes. 20 million
// readings (about 1 GB in memory) is some 50 times the bundled UJIIndoorLoc set. Uploads arrive
// before a training slot is asked for, so many clients uploading at once are bounded together.
struct TrainingLimits {
  size_t max_scans = 2'000'000;           // one training
  size_t max_readings = 20'000'000;       // one training
  size_t max_pending_readings = 40'000'000;  // every TrainingInput of the process together
};

// Not thread-safe; distinct objects may be used on distinct threads (the process-wide count of
// readings held is atomic). Movable; the readings an object holds count until it is destroyed.
class TrainingInput {
 public:
  explicit TrainingInput(TrainingLimits limits = {}) : limits_(limits) {}
  ~TrainingInput();
  TrainingInput(TrainingInput&& other) noexcept;
  TrainingInput& operator=(TrainingInput&& other) noexcept;
  TrainingInput(const TrainingInput&) = delete;
  TrainingInput& operator=(const TrainingInput&) = delete;

  // Readings held by every TrainingInput of the process.
  static size_t PendingReadings();

  // Sets the site and options. Errors: INVALID_ARGUMENT for a bad site name, or when a header was
  // already set (a stream carries one header).
  Status SetHeader(std::string_view site, const v1::TrainOptions& options);

  // One message of a Train stream: the first must carry header.site; later ones must carry no
  // header (or an identical site).
  Status AddMessage(const v1::TrainRequest& message);

  // Errors: INVALID_ARGUMENT naming the field, or when this upload passes its limits;
  // RESOURCE_EXHAUSTED (retry later) when the uploads in progress together hold too much.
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
  // Checks that `scans` more scans holding `readings` readings stay within the limits, and if
  // so counts the readings as held (process-wide too).
  Status Reserve(size_t scans, size_t readings);

  TrainingLimits limits_;
  size_t readings_ = 0;  // in scans_
  bool has_header_ = false;
  std::string site_;
  v1::TrainOptions options_;
  std::vector<LabelledScan> scans_;
  size_t messages_ = 0;
};

}  // namespace fabloc::server
