#!/usr/bin/env python3
"""Where `rtd-bench cost`'s timed pass spends its time: reads `perf script` output of a
`perf record --call-graph dwarf` of `rtd-bench cost` on stdin and counts only the samples of the replay
pass (the one `cost` times: its `cost::run` is inlined into `measure_point`, the recording pass's is not),
by leaf function (self) and by every function on the stack (inclusive); with ARG, the callees directly
below the first frame whose name contains ARG.

    perf record -F 1500 --call-graph dwarf,8192 -o main.data target/release/rtd-bench cost --duration 5
    perf script -i main.data | tools/bench/scripts/replay_profile.py [FUNCTION]
"""
import collections
import re
import sys


def samples(lines):
    frames, raw = [], []
    for line in lines:
        line = line.rstrip("\n")
        if not line.strip():
            if frames:
                yield frames, raw
            frames, raw = [], []
        elif line[:1] in "\t ":
            parts = line.strip().split(" ", 1)
            if len(parts) == 2:
                raw.append(parts[1])
                frames.append(re.sub(r"\+0x[0-9a-f]+$", "", parts[1].split(" (")[0]))
    if frames:
        yield frames, raw


def main():
    target = sys.argv[1] if len(sys.argv) > 1 else None
    leaf, incl, below = collections.Counter(), collections.Counter(), collections.Counter()
    n = total = 0
    for frames, raw in samples(sys.stdin):
        total += 1
        if not any("cost::run+" in r and "(inlined)" in r for r in raw):
            continue
        n += 1
        leaf[frames[0]] += 1
        incl.update(set(frames))
        if target:
            for i, f in enumerate(frames):
                if target in f:
                    below[frames[i - 1] if i else "(self)"] += 1
                    break
    print(f"replay-pass samples: {n} of {total}")
    for name, counter, k in [("self", leaf, 25), ("inclusive", incl, 40), (f"below {target}", below, 20)]:
        if counter:
            print(f"\n{name}:")
            for f, c in counter.most_common(k):
                print(f"{c:7d}  {f[:130]}")


if __name__ == "__main__":
    main()
