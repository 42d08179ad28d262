#!/usr/bin/env python3
"""Per-call overhead of manus.Simulator.step from Python, beside the Rust step it wraps.

Runs the frames of a built-in movement through one Simulator (after a warm-up pass), timing
each `step` call from Python (perf_counter) and reading the Rust pipeline's own time for the
frame (`Frame.compute_seconds`); the overhead is their difference: argument checks and copies,
releasing and taking the GIL, and the Frame object. Prints medians and p99 in microseconds.
Speed is measured here, never asserted in a test. Run after `pip install ./crates/manus-py`:
`python crates/manus-py/bench_step.py [motion] [passes]`.
"""
import sys
import time

import numpy as np

import manus


def main():
    motion = sys.argv[1] if len(sys.argv) > 1 else "open-close"
    passes = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    model = manus.Model.default()
    frames = manus.simulate(model, motion)
    q = np.ascontiguousarray(frames.q)
    qd = np.gradient(q, frames.time, axis=0)
    qdd = np.gradient(qd, frames.time, axis=0)
    sim = manus.Simulator(model)
    for k in range(len(q)):  # warm-up pass
        sim.step(q[k], qd[k], qdd[k], time=frames.time[k])
    wall, compute = [], []
    for _ in range(passes):
        sim.reset()
        for k in range(len(q)):
            start = time.perf_counter()
            f = sim.step(q[k], qd[k], qdd[k], time=frames.time[k])
            wall.append(time.perf_counter() - start)
            compute.append(f.compute_seconds)
    wall, compute = np.array(wall) * 1e6, np.array(compute) * 1e6
    overhead = wall - compute
    print(f"manus.Simulator.step on `{motion}` ({model.name}), {len(wall)} calls, one thread")
    print(f"{'':24s}{'median [us]':>12s}{'p99 [us]':>12s}")
    for name, v in (("Python call (wall)", wall), ("Rust step", compute), ("overhead", overhead)):
        print(f"{name:24s}{np.median(v):12.2f}{np.percentile(v, 99):12.2f}")


if __name__ == "__main__":
    main()
