// libFuzzer target: the model-file loader (SiteModel::Deserialize), then Localize on what it accepts.
//
// Each input is tried twice: as is, and "sealed" (magic, payload length and CRC-32 rewritten to
// match, the format version brought into the readable range), so mutations reach the body parser
// of every format version instead of stopping at the checksum. A model that loads must answer a
// scan without crashing; an error must name the source.
#include <zlib.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include "core/site_model.h"
#include "tests/fuzz/tiny_site.h"

namespace {

constexpr size_t kHeaderBytes = 24;  // magic(8) version(4) reserved(4) payload length(8)
constexpr size_t kTrailerBytes = 4;  // CRC-32

void Check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "contract violated: %s\n", what);
    std::abort();
  }
}

// The format version this build writes (and the newest it reads): that of a model it serializes.
uint32_t NewestFormatVersion() {
  const std::string bytes = fabloc::fuzz::TrainTinySite()->Serialize();
  uint32_t version = 0;
  std::memcpy(&version, bytes.data() + 8, sizeof version);
  return version;
}

std::string Seal(std::string_view input) {
  static const uint32_t newest = NewestFormatVersion();
  std::string bytes(input);
  if (bytes.size() < kHeaderBytes + kTrailerBytes) bytes.resize(kHeaderBytes + kTrailerBytes, '\0');
  std::memcpy(bytes.data(), "FABLOCM\n", 8);
  // The input's own version when readable, else one picked by it: versions 1 to `newest` all fuzzed.
  uint32_t version = 0;
  std::memcpy(&version, bytes.data() + 8, sizeof version);
  if (version < 1 || version > newest) version = 1 + version % newest;
  std::memcpy(bytes.data() + 8, &version, sizeof version);
  const uint64_t payload = bytes.size() - kHeaderBytes - kTrailerBytes;
  std::memcpy(bytes.data() + 16, &payload, sizeof payload);
  const uint32_t crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size() - kTrailerBytes)));
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes, &crc, sizeof crc);
  return bytes;
}

void TryModel(std::string_view bytes) {
  auto model = fabloc::SiteModel::Deserialize(bytes, "fuzz.model");
  if (!model.ok()) {
    Check(model.status().message().find("fuzz.model") != std::string::npos, "error names the source");
    return;
  }
  const fabloc::SiteModel& m = **model;
  Check(m.info().places > 0, "a loaded model has places");
  std::vector<fabloc::Reading> scan;
  const auto& bssids = m.encoder().vocabulary().bssids();
  for (size_t i = 0; i < bssids.size() && i < 16; ++i) scan.push_back({bssids[i], -40.0 - 5.0 * i});
  // An access point the site does not know; a mutated vocabulary may hold any name, this one too.
  std::string unknown = "not-in-vocabulary";
  while (m.encoder().vocabulary().Find(unknown) >= 0) unknown += "+";
  scan.push_back({unknown, -60.0});
  for (auto answer : {fabloc::AnswerMode::kPosterior, fabloc::AnswerMode::kTop1}) {
    fabloc::LocalizeOptions options;
    options.answer = answer;
    options.top_k = 3;
    auto result = m.Localize(scan, options);
    if (!result.ok()) std::fprintf(stderr, "%s\n", result.status().ToString().c_str());
    Check(result.ok(), "a loaded model answers a valid scan");
    Check(result->matches.size() <= 3, "top_k respected");
  }
  Check(!m.Serialize().empty(), "a loaded model serializes");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  TryModel(input);
  TryModel(Seal(input));
  return 0;
}
