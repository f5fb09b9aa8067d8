// split_by_user: writes a users-held-out (or, with --by phone, phones-held-out) train/test split of a
// UJIIndoorLoc-layout CSV file.
//
// The held-out side is chosen by core's SplitByUserOrPhone (whole users, else whole phones, drawn
// with a seed until the fraction is reached), the same rule tuning uses, or SplitByPhone, so `fabloc eval` can be
// checked on users it never trained on. The output rows are the input's lines, byte for byte, with
// the header repeated in both files; outputs are plain CSV.
//
//   split_by_user IN.csv[.gz] TRAIN.csv TEST.csv [--fraction 0.2] [--seed 7] [--by user|phone]
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "core/csv_dataset.h"
#include "core/evaluation.h"
#include "core/site_model.h"

namespace {

int Usage() {
  std::fprintf(stderr, "usage: split_by_user IN.csv[.gz] TRAIN.csv TEST.csv [--fraction F] [--seed N] [--by user|phone]\n");
  return 2;
}

// The text's lines without their '\n' (a final line without one included; a trailing empty one not).
std::vector<std::string_view> Lines(std::string_view text) {
  std::vector<std::string_view> lines;
  while (!text.empty()) {
    const size_t end = text.find('\n');
    lines.push_back(text.substr(0, end));
    if (end == std::string_view::npos) break;
    text.remove_prefix(end + 1);
  }
  return lines;
}

std::string Join(std::string_view header, const std::vector<std::string_view>& rows,
                 const std::vector<size_t>& which) {
  std::string out(header);
  out.push_back('\n');
  for (size_t i : which) {
    out.append(rows[i]);
    out.push_back('\n');
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> positional;
  double fraction = 0.2;
  uint64_t seed = 7;
  bool by_phone = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--by" && i + 1 < argc) {
      const std::string by = argv[++i];
      if (by != "user" && by != "phone") return Usage();
      by_phone = by == "phone";
    } else if ((arg == "--fraction" || arg == "--seed") && i + 1 < argc) {
      char* end = nullptr;
      const char* value = argv[++i];
      if (arg == "--fraction") fraction = std::strtod(value, &end);
      else seed = std::strtoull(value, &end, 10);
      if (end == value || *end != '\0') return Usage();
    } else if (!arg.empty() && arg[0] == '-') {
      return Usage();
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() != 3 || !(fraction > 0.0 && fraction < 1.0)) return Usage();
  const std::string& in = positional[0];

  auto text = fabloc::ReadMaybeGzipFile(in);
  if (!text.ok()) return std::fprintf(stderr, "split_by_user: %s\n", text.status().message().c_str()), 1;
  auto scans = fabloc::ParseUjiCsv(*text, in);
  if (!scans.ok()) return std::fprintf(stderr, "split_by_user: %s\n", scans.status().message().c_str()), 1;
  std::vector<std::string_view> lines = Lines(*text);
  if (lines.size() != scans->size() + 1) {
    std::fprintf(stderr, "split_by_user: %s: %zu data lines but %zu scans (blank or multi-line rows?)\n",
                 in.c_str(), lines.size() - 1, scans->size());
    return 1;
  }
  const std::string_view header = lines.front();
  const std::vector<std::string_view> rows(lines.begin() + 1, lines.end());

  const fabloc::HeldOutSplit split =
      by_phone ? fabloc::SplitByPhone(*scans, fraction, seed) : fabloc::SplitByUserOrPhone(*scans, fraction, seed);
  for (const auto& [path, which] : {std::pair{positional[1], &split.train}, std::pair{positional[2], &split.held_out}}) {
    fabloc::Status s = fabloc::WriteFileAtomically(path, Join(header, rows, *which));
    if (!s.ok()) return std::fprintf(stderr, "split_by_user: %s\n", s.message().c_str()), 1;
  }
  std::set<int32_t> held_users;
  for (size_t i : split.held_out) held_users.insert(by_phone ? (*scans)[i].phone_id : (*scans)[i].user_id);
  std::string users;
  for (int32_t u : held_users) {
    if (!users.empty()) users += ',';
    users += std::to_string(u);
  }
  std::fprintf(stderr, "split_by_user: %zu train, %zu test scans; held-out %s: %s (seed %llu, fraction %g)\n",
               split.train.size(), split.held_out.size(), by_phone ? "phones" : "users", users.c_str(), static_cast<unsigned long long>(seed),
               fraction);
  return 0;
}
