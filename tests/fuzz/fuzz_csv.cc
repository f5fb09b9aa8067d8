// libFuzzer target: the UJIIndoorLoc CSV loader (ParseUjiCsv, and LoadUjiCsvFile for gzip input).
//
// Besides "no crash, no sanitizer report", it checks the loader's contract: an error names the
// source, and every scan it accepts holds only finite readings with non-empty BSSIDs.
#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/csv_dataset.h"

namespace {

void Check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "contract violated: %s\n", what);
    std::abort();
  }
}

void CheckResult(const fabloc::StatusOr<std::vector<fabloc::LabelledScan>>& scans, std::string_view source) {
  if (!scans.ok()) {
    Check(scans.status().message().find(source) != std::string::npos, "error message names the source");
    return;
  }
  Check(!scans->empty(), "an accepted file has at least one scan");
  for (const fabloc::LabelledScan& scan : *scans) {
    Check(std::isfinite(scan.location.x) && std::isfinite(scan.location.y), "finite position");
    for (const fabloc::Reading& r : scan.readings) {
      Check(!r.bssid.empty(), "non-empty BSSID");
      Check(std::isfinite(r.rssi_dbm), "finite RSSI");
      Check(r.rssi_dbm != fabloc::kUjiNotHeard, "'not heard' readings are dropped");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  CheckResult(fabloc::ParseUjiCsv(text, "fuzz.csv"), "fuzz.csv");

  // gzip input goes through the file loader, which detects compression by content.
  if (size >= 2 && data[0] == 0x1f && data[1] == 0x8b) {
    const int fd = memfd_create("fuzz_csv", MFD_CLOEXEC);
    if (fd < 0) return 0;
    if (write(fd, data, size) == static_cast<ssize_t>(size)) {
      const std::string path = "/proc/self/fd/" + std::to_string(fd);
      CheckResult(fabloc::LoadUjiCsvFile(path), path);
    }
    close(fd);
  }
  return 0;
}
