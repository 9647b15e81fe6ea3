"""The cost of calling a pulse from Python over the Rust call itself, in one process.

The Rust side is timed in Rust (`_native._time_rust_pulse`: `api::pulse` timed with `Instant`,
the wing loaded once outside); the Python side is `wingstrike.pulse(...)` timed with
`perf_counter`, so it includes loading the preset, crossing into Rust and back with the GIL
released, the JSON summary and the NumPy arrays. Freeing a result is timed on neither side.

The two run as adjacent pairs, many times: the machine's drift (shared, noisy) moves both
alike, and the median of the pairs' differences is the overhead. Prints it with the medians.

    python python/bench/overhead.py [--pairs 1000]
"""

import argparse
import statistics
import time

import wingstrike as ws
from wingstrike import _native

p = argparse.ArgumentParser()
p.add_argument("--pairs", type=int, default=1000)
a = p.parse_args()

CASE, TD, STEPS = "buckle", 0.02, 500
for series in (False, True):
    rust, py, frame = [], [], []
    for _ in range(20):  # warm both paths
        _native._time_rust_pulse(CASE, TD, STEPS, series, 1)
        ws.pulse(case=CASE, td_frac=TD, steps=STEPS, series=series)
    for _ in range(a.pairs):
        rust.append(_native._time_rust_pulse(CASE, TD, STEPS, series, 1)[0])
        t0 = time.perf_counter()
        r = ws.pulse(case=CASE, td_frac=TD, steps=STEPS, series=series)
        py.append(time.perf_counter() - t0)
        if series:
            t0 = time.perf_counter()
            r.series  # the DataFrame, made on first access
            frame.append(time.perf_counter() - t0)
        del r
    mr, mp = statistics.median(rust), statistics.median(py)
    d = statistics.median(b - a for a, b in zip(rust, py))
    print(
        f"series={series!s:5}  Rust call {mr * 1e3:.3f} ms  Python call {mp * 1e3:.3f} ms  "
        f"overhead {d * 1e6:+.1f} µs = {100 * d / mr:+.2f} % (median of {a.pairs} paired differences)"
    )
    if frame:
        print(f"              the series' DataFrame on first access: {statistics.median(frame) * 1e6:.0f} µs")
