#!/usr/bin/env python3
"""Writes localize request bodies for wrk (one proto3-JSON LocalizeRequest per line) from a
UJIIndoorLoc CSV, picking scans evenly over the file, as tools/wrk/localize.lua expects.

usage: make_localize_bodies.py [CSV(.gz)] [COUNT] > bodies.jsonl
"""
import csv
import gzip
import json
import sys

path = sys.argv[1] if len(sys.argv) > 1 else "data/ujiindoorloc-training.csv.gz"
count = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
opener = gzip.open if open(path, "rb").read(2) == b"\x1f\x8b" else open
with opener(path, "rt", newline="") as f:
    rows = list(csv.reader(f))
header, rows = rows[0], rows[1:]
waps = [i for i, name in enumerate(header) if name.startswith("WAP")]
scans = []
for row in rows:
    readings = [{"bssid": header[i], "rssiDbm": float(row[i])} for i in waps if float(row[i]) != 100.0]
    if readings:
        scans.append(readings)
for k in range(min(count, len(scans))):
    print(json.dumps({"readings": scans[k * len(scans) // min(count, len(scans))]}, separators=(",", ":")))
