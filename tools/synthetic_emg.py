#!/usr/bin/env python3
"""Writes fixtures/emg/synthetic.csv: 3 s of two raw surface-EMG channels at 1 kHz, the
example recording for `manus emg process` (with fixtures/emg/example-map.ron).

Each channel is seeded Gaussian noise (random.Random(20261215)) band-limited by a 3-sample
moving average, with an amplitude envelope: `EDC` bursts while the hand opens (0.5-1.0 s and
2.0-2.5 s), `FDS` while it closes (1.0-1.5 s and 2.5-3.0 s), over a 5 % resting level. Units
are arbitrary (an amplifier's volts). Standard library only; run from the repository root."""
import math
import random

rng = random.Random(20261215)
rate, seconds = 1000, 3.0
n = int(rate * seconds)


def envelope(t, bursts):
    level = 0.05
    for a, b in bursts:
        if a <= t < b:
            level = max(level, math.sin(math.pi * (t - a) / (b - a)))
    return level


raw = {name: [rng.gauss(0.0, 1.0) for _ in range(n + 2)] for name in ("EDC", "FDS")}
bursts = {"EDC": [(0.5, 1.0), (2.0, 2.5)], "FDS": [(1.0, 1.5), (2.5, 3.0)]}
with open("fixtures/emg/synthetic.csv", "w") as f:
    f.write("time,EDC,FDS\n")
    for k in range(n):
        t = k / rate
        row = []
        for name in ("EDC", "FDS"):
            noise = (raw[name][k] + raw[name][k + 1] + raw[name][k + 2]) / 3.0
            row.append(f"{0.4 * envelope(t, bursts[name]) * noise:.6f}")
        f.write(f"{t:.3f},{','.join(row)}\n")
