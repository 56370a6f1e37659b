#!/usr/bin/env python3
"""The most overruns of rtd's control loop within any sliding window, from the daemon's overrun log lines.

    rtd --sim --duration 300 2>&1 | tee run.log; python3 tools/bench/scripts/overrun_windows.py run.log

Each `cycle N: overrun, K period(s) skipped (late L ns, busy B ns)` line is placed on the time line of due times
(cycle number plus the periods skipped before it, times the period), so the log thread's batching does not
matter. Prints, per window, the largest count of overruns within it: what `[rt] overrun_budget` /
`overrun_window_ms` are judged against (docs/faults.md, "Timing").
"""
import re
import sys

LINE = re.compile(r"cycle (\d+): overrun, (\d+) period\(s\) skipped \(late (\d+) ns, busy (\d+) ns\)")


def main() -> None:
    period_ms = 1.0
    args = sys.argv[1:]
    if args[:1] == ["--period-ms"]:
        period_ms, args = float(args[1]), args[2:]
    paths = args or ["-"]
    for path in paths:
        events, skipped = [], 0
        with (sys.stdin if path == "-" else open(path)) as f:
            for line in f:
                m = LINE.search(line)
                if not m:
                    continue
                cycle, k, late, busy = map(int, m.groups())
                events.append(((cycle + skipped) * period_ms, late + busy))
                skipped += k
        worst = max((e[1] for e in events), default=0) / 1e6
        print(f"{path}: {len(events)} overruns, {skipped} periods skipped, worst {worst:.1f} ms past due")
        for window in (20, 50, 100, 200, 500, 1000):
            best, j = 0, 0
            for i, (t, _) in enumerate(events):
                while t - events[j][0] > window:
                    j += 1
                best = max(best, i - j + 1)
            print(f"  window {window:5d} ms: at most {best} overruns")


if __name__ == "__main__":
    main()
