#!/usr/bin/env python3
"""Where a server's CPU went, from `perf script -F ip,sym,dso` of a call-graph profile.

usage: perf script -i FILE -F ip,sym,dso | profile_split.py [CPU_US_PER_REQUEST]

Each sample goes to the part that caused it, by its stack rather than by the function it stopped
in, so that a malloc, a memset or a std::sort the engine calls counts as the engine's, and a futex
wake or a send(2) counts as the code that asked for it:
  engine       under fabloc::SiteModel::Localize (core's answer, libm and libc calls included)
  fabloc server  otherwise, the innermost frame of fabloc's own code or of an HTTP/gRPC stack is
               fabloc's (server/: routing, JSON, the hand-off to the pool, metrics, logging, ...);
               generated protobuf code is its caller's
  stack        that frame is cpp-httplib's or gRPC's (its parsing, its reads and writes, and the
               kernel work they ask for)
  unattributed no such frame (interrupts, unwinding that stopped early)
It also gives the flat kernel share (samples stopped in the kernel, whoever asked), and the
largest of fabloc's server functions, each with what it calls.
"""
import collections
import re
import sys

STACK_DSO = re.compile(r"libcpp-httplib|libgrpc|libgpr|libaddress_sorting|libupb|libabsl")
STACK_SYM = re.compile(r"^(httplib::|grpc::|grpc_|gpr_|absl::)|^std::.*<(httplib|grpc)::")


def frames(lines):
    """Yields each sample's frames, innermost first, as (symbol, dso)."""
    stack = []
    for line in lines:
        line = line.rstrip("\n")
        if not line.strip():
            if stack:
                yield stack
            stack = []
            continue
        m = re.match(r"\s*[0-9a-f]+\s+(.*)\s+\((.*)\)$", line)
        if m:
            stack.append((m.group(1), m.group(2)))
    if stack:
        yield stack


def short(sym):
    sym = sym.replace("(anonymous namespace)", "anon")
    if sym.startswith("std::") and "fabloc::server::" in sym:  # a lambda of fabloc's, by its owner
        sym = sym[sym.index("fabloc::server::"):]
    return re.sub(r"[(<].*", "", sym)[:60]


def part_of(stack):
    if any(sym.startswith("fabloc::SiteModel::Localize") for sym, _ in stack):
        return "engine", None
    for i, (sym, dso) in enumerate(stack):
        if sym.startswith("fabloc::v1::"):
            continue  # generated protobuf code: its caller says whose work it is
        if sym.startswith("fabloc::") or (sym.startswith("std::") and "fabloc::server::" in sym):
            return "fabloc server", short(sym)
        if STACK_DSO.search(dso) or STACK_SYM.search(sym):
            return "stack", None
    return "unattributed", None


def main():
    cpu_us = float(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] else 0.0
    parts = collections.Counter()
    paths = collections.Counter()
    kernel = 0
    total = 0
    for stack in frames(sys.stdin):
        total += 1
        if stack[0][1].startswith("[kernel"):
            kernel += 1
        part, path = part_of(stack)
        parts[part] += 1
        if path:
            paths[path] += 1
    if total == 0:
        print("no samples")
        return
    order = ["engine", "fabloc server", "stack", "unattributed"]
    line = ", ".join(f"{p} {100 * parts[p] / total:.0f} %" for p in order)
    line += f" (kernel, flat: {100 * kernel / total:.0f} %); {total} samples"
    if cpu_us > 0:
        line += "; of " + f"{cpu_us:.0f} us per request: " + ", ".join(
            f"{p} {cpu_us * parts[p] / total:.0f} us" for p in order)
    print(line)
    for path, n in paths.most_common(6):
        print(f"    {100 * n / total:5.1f} %  fabloc server  {path} (and what it calls)")


if __name__ == "__main__":
    main()
