#!/usr/bin/env python3
"""Regenerate scipy's numbers for the Butterworth designs and zero-phase filtering manus-emg
implements (crates/manus-emg/tests/reference/scipy_butter.json).

For each case: scipy.signal.butter's transfer function (b, a) and, for some, the output of
scipy.signal.sosfiltfilt (default odd padding) on a deterministic test signal. The tests compare
manus-emg's own design and filtering with these numbers. Requires `pip install scipy` (written
against scipy 1.16); not used by the tests, which read the committed JSON.
"""
import json
import os

import numpy as np
import scipy
from scipy import signal

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "..", "crates", "manus-emg", "tests", "reference", "scipy_butter.json")

CASES = [
    # name, order, btype, cut-offs [Hz], fs [Hz], filtfilt test signal?
    ("emg band-pass 20-450 Hz, order 4, fs 2000", 4, "bandpass", [20.0, 450.0], 2000.0, True),
    ("envelope low-pass 6 Hz, order 4, fs 2000", 4, "lowpass", [6.0], 2000.0, True),
    ("envelope low-pass 6 Hz, order 2, fs 500", 2, "lowpass", [6.0], 500.0, True),
    ("odd low-pass 100 Hz, order 5, fs 1000", 5, "lowpass", [100.0], 1000.0, True),
    ("high-pass 10 Hz, order 3, fs 1000", 3, "highpass", [10.0], 1000.0, True),
    ("band-pass 10-100 Hz, order 3, fs 1000", 3, "bandpass", [10.0, 100.0], 1000.0, False),
]


def test_signal(n, fs):
    t = np.arange(n) / fs
    k = np.arange(n)
    return np.sin(2 * np.pi * 5 * t) + 0.5 * np.sin(2 * np.pi * 200 * t) + 0.1 * (((k * 7919) % 13) - 6) / 6


def main():
    cases = []
    for name, order, btype, freqs, fs, with_signal in CASES:
        wn = freqs[0] if len(freqs) == 1 else freqs
        b, a = signal.butter(order, wn, btype=btype, fs=fs)
        case = {"name": name, "order": order, "btype": btype, "freqs": freqs, "fs": fs,
                "b": b.tolist(), "a": a.tolist()}
        if with_signal:
            sos = signal.butter(order, wn, btype=btype, fs=fs, output="sos")
            x = test_signal(600, fs)
            case["input"] = x.tolist()
            case["filtfilt"] = signal.sosfiltfilt(sos, x).tolist()
        cases.append(case)
    with open(OUT, "w") as f:
        json.dump({"scipy": scipy.__version__, "cases": cases}, f, indent=1)
        f.write("\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
