// The process_* figures from /proc/self; see process_metrics.h.
#include "server/process_metrics.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <vector>

namespace fabloc::server {
namespace {

std::string ReadFile(const char* path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The fields of /proc/self/stat after the command (its second field, in parentheses, may hold
// spaces): the first returned is field 3, the process state.
std::vector<std::string> StatFieldsAfterCommand() {
  const std::string stat = ReadFile("/proc/self/stat");
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return {};
  std::istringstream rest(stat.substr(close + 1));
  return std::vector<std::string>(std::istream_iterator<std::string>(rest), {});
}

// The "btime" line of /proc/stat: when the machine booted, in seconds since the epoch; -1 unread.
double BootTimeSeconds() {
  std::istringstream stat(ReadFile("/proc/stat"));
  std::string key;
  double value = 0.0;
  while (stat >> key) {
    if (key == "btime" && stat >> value) return value;
    stat.ignore(1 << 20, '\n');
  }
  return -1.0;
}

double Number(const std::string& text) { return std::strtod(text.c_str(), nullptr); }

void Add(std::string* out, const char* name, const char* type, const char* help, double value) {
  char number[64];
  std::snprintf(number, sizeof number, "%.15g", value);  // ticks and pages: 15 digits hold them exactly
  *out += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n" + name + " " +
          number + "\n";
}

}  // namespace

std::string ProcessMetricsText() {
  std::string out;
  const double ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
  const double page = static_cast<double>(sysconf(_SC_PAGESIZE));
  // Fields 14 and 15 (utime, stime) and 22 (starttime, in clock ticks since boot) of
  // /proc/self/stat, counted from 3 here.
  const std::vector<std::string> stat = StatFieldsAfterCommand();
  if (stat.size() > 19 && ticks > 0) {
    const double cpu = (Number(stat[11]) + Number(stat[12])) / ticks;
    Add(&out, "process_cpu_seconds_total", "counter", "User and system CPU time spent, in seconds.", cpu);
    const double boot = BootTimeSeconds();
    if (boot >= 0.0) {
      Add(&out, "process_start_time_seconds", "gauge", "When the process started, in seconds since the epoch.",
          boot + Number(stat[19]) / ticks);
    }
  }
  std::istringstream statm(ReadFile("/proc/self/statm"));
  double virtual_pages = 0.0, resident_pages = 0.0;
  if (statm >> virtual_pages >> resident_pages && page > 0) {
    Add(&out, "process_virtual_memory_bytes", "gauge", "Virtual memory size in bytes.", virtual_pages * page);
    Add(&out, "process_resident_memory_bytes", "gauge", "Resident memory size in bytes.", resident_pages * page);
  }
  std::error_code error;
  std::filesystem::directory_iterator fds("/proc/self/fd", error);
  if (!error) {
    double open = 0.0;
    for (auto it = fds; it != std::filesystem::directory_iterator(); it.increment(error)) {
      if (error) break;
      open += 1.0;
    }
    if (!error) Add(&out, "process_open_fds", "gauge", "Number of open file descriptors.", open);
  }
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur != RLIM_INFINITY) {
    Add(&out, "process_max_fds", "gauge", "Maximum number of open file descriptors.",
        static_cast<double>(files.rlim_cur));
  }
  return out;
}

}  // namespace fabloc::server
