// UJIIndoorLoc CSV loading; see csv_dataset.h.
//
// The parser walks the text once with memchr and parses numbers with std::from_chars, so the
// bundled 42 MB file parses in a fraction of a second. Files are streamed, a line at a time. Fields may be wrapped in double quotes (no
// embedded commas) and surrounded by spaces; lines may end in CRLF.
#include "core/csv_dataset.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <unordered_set>

#include <sys/stat.h>
#include <zlib.h>

namespace fabloc {
namespace {

constexpr double kMinRssi = -150.0;
constexpr double kMaxRssi = 0.0;

// Files are read, and gzip inflated, a chunk at a time. The buffers are allocated per load and left
// uninitialised: a training upload of a few KB must not cost the page faults of zero-filling
// megabytes (a 1 MB zero-filled buffer per load made a small gzip input 10x slower to read under
// ASan, and the CSV fuzzer 10x slower).
constexpr size_t kChunkBytes = size_t{1} << 16;

enum class ColumnKind { kWap, kLongitude, kLatitude, kFloor, kBuilding, kUserId, kPhoneId, kTimestamp, kIgnored };

struct Column {
  std::string name;
  ColumnKind kind = ColumnKind::kIgnored;
};

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

std::string Quoted(std::string_view field) {
  constexpr size_t kMaxShown = 40;
  std::string out = "\"";
  out.append(field.substr(0, kMaxShown));
  if (field.size() > kMaxShown) out.append("...");
  out.append("\"");
  return out;
}

enum class NumberError { kNone, kNotNumber, kNotFinite };

NumberError ParseDouble(std::string_view field, double* out) {
  std::string_view s = Trim(field);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return NumberError::kNotNumber;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *out);
  if (ec != std::errc() || ptr != end) return NumberError::kNotNumber;
  if (!std::isfinite(*out)) return NumberError::kNotFinite;
  return NumberError::kNone;
}

// Parses an integer column; "3" and "3.0" are accepted, "3.5" is not.
bool ParseInteger(std::string_view field, int64_t min, int64_t max, int64_t* out, std::string* why) {
  std::string_view s = Trim(field);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *out);
  if (s.empty() || ec != std::errc() || ptr != end) {
    double d = 0.0;
    NumberError e = ParseDouble(field, &d);
    if (e == NumberError::kNotNumber) { *why = "is not a number"; return false; }
    if (e == NumberError::kNotFinite) { *why = "is not a finite number"; return false; }
    if (d != std::floor(d)) { *why = "is not an integer"; return false; }
    if (d < static_cast<double>(min) || d > static_cast<double>(max)) { *why = "is out of range"; return false; }
    *out = static_cast<int64_t>(d);
  }
  if (*out < min || *out > max) { *why = "is out of range"; return false; }
  return true;
}

ColumnKind KindOf(std::string_view name) {
  if (name.substr(0, 3) == "WAP") return ColumnKind::kWap;
  if (name == "LONGITUDE") return ColumnKind::kLongitude;
  if (name == "LATITUDE") return ColumnKind::kLatitude;
  if (name == "FLOOR") return ColumnKind::kFloor;
  if (name == "BUILDINGID") return ColumnKind::kBuilding;
  if (name == "USERID") return ColumnKind::kUserId;
  if (name == "PHONEID") return ColumnKind::kPhoneId;
  if (name == "TIMESTAMP") return ColumnKind::kTimestamp;
  return ColumnKind::kIgnored;
}

bool IsBlank(std::string_view line) { return Trim(line).empty() && line.find('"') == std::string_view::npos; }

Status ParseHeader(std::string_view line, std::string_view source, std::vector<Column>* columns) {
  std::string prefix = std::string(source) + " line 1";
  std::unordered_set<std::string_view> seen;  // views into `line`
  columns->reserve(static_cast<size_t>(std::count(line.begin(), line.end(), ',')) + 1);
  size_t start = 0;
  while (true) {
    size_t comma = line.find(',', start);
    std::string_view raw = line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    const std::string_view name = Trim(raw);
    if (!name.empty() && !seen.insert(name).second) {
      return Status::InvalidArgument(prefix + " column " + std::string(name) + ": the column appears twice in the header");
    }
    columns->push_back(Column{std::string(name), KindOf(name)});
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  bool has_wap = false;
  for (const Column& c : *columns) has_wap = has_wap || c.kind == ColumnKind::kWap;
  if (!has_wap) {
    return Status::InvalidArgument(prefix + ": the header has no access point column (names starting with WAP)");
  }
  for (const char* required : {"LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID"}) {
    if (!seen.count(required)) {
      return Status::InvalidArgument(prefix + " column " + required + ": required column is missing from the header");
    }
  }
  return Status::Ok();
}

// Parses one data row into `scan`.
Status ParseRow(std::string_view line, size_t line_no, const std::vector<Column>& columns, std::string_view source,
                LabelledScan* scan) {
  auto error = [&](const std::string& column, const std::string& what) {
    return Status::InvalidArgument(std::string(source) + " line " + std::to_string(line_no) + " column " + column +
                                   ": " + what);
  };
  const char* p = line.data();
  const char* end = line.data() + line.size();
  size_t index = 0;
  while (true) {
    const char* field_end = p;
    while (field_end != end && *field_end != ',') ++field_end;  // fields are short: no memchr
    bool comma = field_end != end;
    std::string_view field(p, static_cast<size_t>(field_end - p));
    if (index >= columns.size()) {
      return error(std::to_string(index + 1),
                   "extra field beyond the " + std::to_string(columns.size()) + " columns of the header");
    }
    const Column& column = columns[index];
    if (column.kind == ColumnKind::kWap && field == "100") {
      // The common case by far: not heard.
    } else if (column.kind == ColumnKind::kWap || column.kind == ColumnKind::kLongitude ||
        column.kind == ColumnKind::kLatitude) {
      double value = 0.0;
      NumberError e = ParseDouble(field, &value);
      if (e == NumberError::kNotNumber) return error(column.name, Quoted(field) + " is not a number");
      if (e == NumberError::kNotFinite) return error(column.name, Quoted(field) + " is not a finite number");
      if (column.kind == ColumnKind::kWap) {
        if (value != kUjiNotHeard) {
          if (value < kMinRssi || value > kMaxRssi) {
            return error(column.name, Quoted(field) + " is out of range: RSSI must be in [-150, 0] dBm or 100 (not heard)");
          }
          scan->readings.push_back(Reading{column.name, value});
        }
      } else if (column.kind == ColumnKind::kLongitude) {
        scan->location.x = value;
      } else {
        scan->location.y = value;
      }
    } else if (column.kind != ColumnKind::kIgnored) {
      int64_t value = 0;
      std::string why;
      bool is_timestamp = column.kind == ColumnKind::kTimestamp;
      int64_t min = is_timestamp ? std::numeric_limits<int64_t>::min() : std::numeric_limits<int32_t>::min();
      int64_t max = is_timestamp ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int32_t>::max();
      if (!ParseInteger(field, min, max, &value, &why)) return error(column.name, Quoted(field) + " " + why);
      switch (column.kind) {
        case ColumnKind::kFloor: scan->location.floor = static_cast<int32_t>(value); break;
        case ColumnKind::kBuilding: scan->location.building = static_cast<int32_t>(value); break;
        case ColumnKind::kUserId: scan->user_id = static_cast<int32_t>(value); break;
        case ColumnKind::kPhoneId: scan->phone_id = static_cast<int32_t>(value); break;
        default: scan->timestamp = value; break;
      }
    }
    ++index;
    if (!comma) break;
    p = field_end + 1;
  }
  if (index != columns.size()) {
    return error(columns[index].name.empty() ? std::to_string(index + 1) : columns[index].name,
                 "missing: the row has " + std::to_string(index) + " fields, the header " +
                     std::to_string(columns.size()));
  }
  return Status::Ok();
}

// The rows of a CSV, fed one line at a time (from text in memory or streamed from a file), so a
// file is never held whole: the UJIIndoorLoc layout has a column per access point, and a site k
// times the size has k times the rows of k times the width.
class UjiCsvParser {
 public:
  explicit UjiCsvParser(std::string_view source) : source_(source) {}

  // One line without its '\n' (a trailing '\r' is dropped here).
  Status Line(std::string_view line) {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++line_no_;
    if (line_no_ == 1) {
      if (line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
      if (IsBlank(line)) return EmptyFile();
      FABLOC_RETURN_IF_ERROR(ParseHeader(line, source_, &columns_));
      for (const Column& c : columns_) wap_columns_ += c.kind == ColumnKind::kWap;
      return Status::Ok();
    }
    // Blank lines may only end the file.
    if (IsBlank(line)) {
      if (first_blank_line_ == 0) first_blank_line_ = line_no_;
      return Status::Ok();
    }
    if (first_blank_line_ != 0) {
      return Status::InvalidArgument(std::string(source_) + " line " +
                                     std::to_string(first_blank_line_) + " column " +
                                     columns_[0].name + ": empty row");
    }
    LabelledScan& scan = scans_.emplace_back();
    scan.readings.reserve(std::min<size_t>(wap_columns_, 64));
    FABLOC_RETURN_IF_ERROR(ParseRow(line, line_no_, columns_, source_, &scan));
    scan.readings.shrink_to_fit();
    return Status::Ok();
  }

  StatusOr<std::vector<LabelledScan>> Finish() {
    if (line_no_ == 0) return EmptyFile();
    if (scans_.empty()) {
      return Status::InvalidArgument(std::string(source_) + " line 2: no data rows after the header");
    }
    scans_.shrink_to_fit();
    return std::move(scans_);
  }

 private:
  Status EmptyFile() const {
    return Status::InvalidArgument(std::string(source_) + " line 1: empty file (no header row)");
  }

  const std::string_view source_;
  std::vector<Column> columns_;
  size_t wap_columns_ = 0;
  std::vector<LabelledScan> scans_;
  size_t line_no_ = 0;
  size_t first_blank_line_ = 0;
};

// Cuts a stream of chunks into lines for `parser`, carrying a line that spans chunks.
class LineSplitter {
 public:
  explicit LineSplitter(UjiCsvParser* parser) : parser_(parser) {}

  Status Add(std::string_view chunk) {
    while (!chunk.empty()) {
      const void* nl = std::memchr(chunk.data(), '\n', chunk.size());
      if (nl == nullptr) {
        carry_.append(chunk);
        return Status::Ok();
      }
      const size_t len = static_cast<size_t>(static_cast<const char*>(nl) - chunk.data());
      if (carry_.empty()) {
        FABLOC_RETURN_IF_ERROR(parser_->Line(chunk.substr(0, len)));
      } else {
        carry_.append(chunk.substr(0, len));
        FABLOC_RETURN_IF_ERROR(parser_->Line(carry_));
        carry_.clear();
      }
      chunk.remove_prefix(len + 1);
    }
    return Status::Ok();
  }

  // The last line, when the input does not end in a newline.
  Status End() {
    if (carry_.empty()) return Status::Ok();
    Status s = parser_->Line(carry_);
    carry_.clear();
    return s;
  }

 private:
  UjiCsvParser* parser_;
  std::string carry_;
};

// The next piece of compressed input (size 0: no more), and where each piece of text goes.
using InflateInput = std::function<Status(const unsigned char** data, size_t* size)>;
using InflateOutput = std::function<Status(std::string_view text)>;

// Inflates gzip data (one member or several, as `cat a.gz b.gz` makes) piece by piece.
Status Inflate(const InflateInput& input, const InflateOutput& output, const std::string& path) {
  z_stream zs{};
  if (inflateInit2(&zs, 16 + MAX_WBITS) != Z_OK) return Status::Internal(path + ": cannot initialise zlib");
  const std::unique_ptr<char[]> out = std::make_unique_for_overwrite<char[]>(kChunkBytes);
  bool eof = false;
  auto refill = [&]() -> Status {
    if (zs.avail_in != 0 || eof) return Status::Ok();
    const unsigned char* data = nullptr;
    size_t size = 0;
    FABLOC_RETURN_IF_ERROR(input(&data, &size));
    eof = size == 0;
    zs.next_in = const_cast<Bytef*>(data);
    zs.avail_in = static_cast<uInt>(size);
    return Status::Ok();
  };
  Status status;
  while (status.ok()) {
    status = refill();
    if (!status.ok()) break;
    zs.next_out = reinterpret_cast<Bytef*>(out.get());
    zs.avail_out = static_cast<uInt>(kChunkBytes);
    const int rc = inflate(&zs, Z_NO_FLUSH);
    const size_t produced = kChunkBytes - zs.avail_out;
    if (produced > 0) status = output(std::string_view(out.get(), produced));
    if (!status.ok()) break;
    if (rc == Z_STREAM_END) {
      status = refill();
      if (!status.ok() || zs.avail_in == 0) break;
      // Another gzip member follows.
      if (zs.avail_in < 2 || zs.next_in[0] != 0x1f || zs.next_in[1] != 0x8b) {
        status = Status::InvalidArgument(path + ": trailing garbage after the gzip data");
        break;
      }
      inflateReset(&zs);
      continue;
    }
    if (rc == Z_BUF_ERROR && zs.avail_in == 0 && eof) {
      status = Status::InvalidArgument(path + ": truncated gzip data");
      break;
    }
    if (rc != Z_OK && rc != Z_BUF_ERROR) {
      status = Status::InvalidArgument(path + ": corrupt gzip data (" +
                                       (zs.msg ? zs.msg : "zlib error " + std::to_string(rc)) + ")");
      break;
    }
  }
  inflateEnd(&zs);
  return status;
}

Status Gunzip(const std::string& compressed, const std::string& path, std::string* out) {
  if (compressed.size() >= 4) {  // ISIZE trailer: the uncompressed size mod 2^32, a reservation hint.
    const auto* t = reinterpret_cast<const unsigned char*>(compressed.data() + compressed.size() - 4);
    uint32_t isize = t[0] | (t[1] << 8) | (t[2] << 16) | (static_cast<uint32_t>(t[3]) << 24);
    // Deflate expands at most 1032:1; a larger claim is a corrupt (or hostile) trailer.
    constexpr size_t kMaxDeflateRatio = 1032;
    if (isize < (1u << 30) && isize / kMaxDeflateRatio <= compressed.size()) out->reserve(isize);
  }
  bool given = false;
  return Inflate(
      [&](const unsigned char** data, size_t* size) {
        *data = reinterpret_cast<const unsigned char*>(compressed.data());
        *size = given ? 0 : compressed.size();
        given = true;
        return Status::Ok();
      },
      [&](std::string_view text) {
        out->append(text);
        return Status::Ok();
      },
      path);
}

// Streams the gzip file `f` (whose first bytes, `first`, were already read) to `lines`.
Status StreamGunzip(std::FILE* f, std::string first, const std::string& path, LineSplitter* lines) {
  const std::unique_ptr<unsigned char[]> buffer = std::make_unique_for_overwrite<unsigned char[]>(kChunkBytes);
  bool first_given = false;
  return Inflate(
      [&](const unsigned char** data, size_t* size) -> Status {
        if (!first_given) {
          first_given = true;
          *data = reinterpret_cast<const unsigned char*>(first.data());
          *size = first.size();
          return Status::Ok();
        }
        *size = std::fread(buffer.get(), 1, kChunkBytes, f);
        *data = buffer.get();
        if (*size == 0 && std::ferror(f)) {
          return Status::InvalidArgument(path + ": cannot read: " + std::strerror(errno));
        }
        return Status::Ok();
      },
      [&](std::string_view text) { return lines->Add(text); }, path);
}

Status OpenError(const std::string& path) {
  const int err = errno;
  std::string message = path + ": cannot open: " + std::strerror(err);
  if (err == ENOENT) return Status::NotFound(message);
  if (err == EACCES) return Status::PermissionDenied(message);
  return Status::InvalidArgument(message);
}

}  // namespace

StatusOr<std::vector<LabelledScan>> ParseUjiCsv(std::string_view text, std::string_view source_name) {
  UjiCsvParser parser(source_name);
  LineSplitter lines(&parser);
  FABLOC_RETURN_IF_ERROR(lines.Add(text));
  FABLOC_RETURN_IF_ERROR(lines.End());
  return parser.Finish();
}

StatusOr<std::vector<LabelledScan>> LoadUjiCsvFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return OpenError(path);
  UjiCsvParser parser(path);
  LineSplitter lines(&parser);
  Status status;
  std::string first(2, '\0');
  first.resize(std::fread(first.data(), 1, 2, f));
  if (first.size() == 2 && static_cast<unsigned char>(first[0]) == 0x1f &&
      static_cast<unsigned char>(first[1]) == 0x8b) {
    status = StreamGunzip(f, std::move(first), path, &lines);
  } else {
    status = lines.Add(first);
    const std::unique_ptr<char[]> buffer = std::make_unique_for_overwrite<char[]>(kChunkBytes);
    size_t n = 0;
    while (status.ok() && (n = std::fread(buffer.get(), 1, kChunkBytes, f)) > 0) {
      status = lines.Add(std::string_view(buffer.get(), n));
    }
    if (status.ok() && std::ferror(f)) {
      status = Status::InvalidArgument(path + ": cannot read: " + std::strerror(errno));
    }
  }
  std::fclose(f);
  FABLOC_RETURN_IF_ERROR(status);
  FABLOC_RETURN_IF_ERROR(lines.End());
  return parser.Finish();
}

StatusOr<std::string> ReadMaybeGzipFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    int err = errno;
    std::string message = path + ": cannot open: " + std::strerror(err);
    if (err == ENOENT) return Status::NotFound(message);
    if (err == EACCES) return Status::PermissionDenied(message);
    return Status::InvalidArgument(message);
  }
  std::string data;
  struct stat st {};
  if (fstat(fileno(f), &st) == 0 && S_ISREG(st.st_mode)) data.reserve(static_cast<size_t>(st.st_size));
  char buffer[1 << 16];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0) data.append(buffer, n);
  bool failed = std::ferror(f);
  int err = errno;
  std::fclose(f);
  if (failed) return Status::InvalidArgument(path + ": cannot read: " + std::strerror(err));
  if (data.size() < 2 || static_cast<unsigned char>(data[0]) != 0x1f || static_cast<unsigned char>(data[1]) != 0x8b) {
    return data;
  }
  std::string text;
  FABLOC_RETURN_IF_ERROR(Gunzip(data, path, &text));
  return text;
}

}  // namespace fabloc
