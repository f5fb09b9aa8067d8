#!/usr/bin/env python3
"""A flame graph (SVG) of a server's CPU, from `perf script -F ip,sym,dso` of a call-graph profile.

usage: perf script -i FILE -F ip,sym,dso | flamegraph.py TITLE > out.svg

Each sample's stack, outermost frame at the bottom, is one column; a box is a function on the
stacks that pass through it, as wide as its share of the samples (hover: the whole name, the
samples and the share). Boxes are coloured by the part of the server their samples count for, as
profile_split.py splits them: the engine, fabloc's server code, the HTTP or gRPC stack, the rest.
Boxes under a thousandth of the width are left out. It exists because Debian packages no flame
graph tool: measure.sh draws one per profiled row (FABLOC_MEASURE_FLAMEGRAPHS=DIR).
"""
import collections
import html
import sys

from profile_split import frames, part_of, short

WIDTH = 1200
ROW = 16
LEAST_SHARE = 0.001
COLOURS = {"engine": "#e8743b", "fabloc server": "#4a90d9", "stack": "#8fbf5a", "unattributed": "#b0b0b0"}


class Node:
    def __init__(self):
        self.samples = 0
        self.parts = collections.Counter()
        self.children = {}


def build(stacks):
    """The tree of stacks, outermost frame first, each node counting its samples by part."""
    root = Node()
    for stack in stacks:
        part, _ = part_of(stack)
        root.samples += 1
        root.parts[part] += 1
        node = root
        for sym, _dso in reversed(stack):
            node = node.children.setdefault(short(sym) or "?", Node())
            node.samples += 1
            node.parts[part] += 1
    return root


def boxes(node, total, depth, x, out):
    """Appends (x, depth, width, name, part, samples) for the children of `node`, from x; a box
    takes the colour of the part most of its samples count for."""
    for name, child in sorted(node.children.items()):
        width = child.samples / total
        if width >= LEAST_SHARE:
            out.append((x, depth, width, name, child.parts.most_common(1)[0][0], child.samples))
            boxes(child, total, depth + 1, x, out)
        x += width


def svg(title, root):
    total = max(root.samples, 1)
    out = []
    boxes(root, total, 0, 0.0, out)
    depth = 1 + max((b[1] for b in out), default=0)
    height = (depth + 3) * ROW
    legend = "  ".join(f"{p} {100 * root.parts[p] / total:.0f} %" for p in COLOURS)
    lines = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'font-family="monospace" font-size="11">',
        f'<rect width="{WIDTH}" height="{height}" fill="#ffffff"/>',
        f'<text x="4" y="{ROW - 3}" font-size="13">{html.escape(title)}: {root.samples} samples; '
        f'{html.escape(legend)}</text>',
    ]
    for x, level, width, name, part, samples in out:
        px, pw = x * WIDTH, width * WIDTH
        py = height - (level + 1) * ROW
        label = html.escape(name[: max(0, int(pw / 7) - 1)])
        tip = html.escape(f"{name} ({part}): {samples} samples, {100 * width:.1f} %")
        lines.append(
            f'<g><title>{tip}</title><rect x="{px:.1f}" y="{py}" width="{max(pw - 0.5, 0.5):.1f}" '
            f'height="{ROW - 1}" fill="{COLOURS[part]}"/>'
            + (f'<text x="{px + 2:.1f}" y="{py + ROW - 4}">{label}</text>' if len(label) >= 3 else "")
            + "</g>")
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: perf script -i FILE -F ip,sym,dso | flamegraph.py TITLE > out.svg")
    root = build(frames(sys.stdin))
    if root.samples == 0:
        sys.exit("flamegraph.py: no samples in the perf script on standard input")
    sys.stdout.write(svg(sys.argv[1], root))


if __name__ == "__main__":
    main()
