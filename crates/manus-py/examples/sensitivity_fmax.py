#!/usr/bin/env python3
"""How sensitive are open-close's muscle forces to each muscle's strength?

A Monte Carlo study on Dask: N samples (default 500), each scaling every muscle's f_max of
hand38 by its own factor drawn uniformly from [0.8, 1.2] (seeded: sample k uses
random.Random(SEED + k)), simulating open-close, and keeping each job's file (summary and
arrays) in OUT. Then, for each muscle's peak force over the movement: its spread over the
samples (coefficient of variation) and the factor it depends on most (Spearman's rank
correlation with each muscle's factor). Prints a markdown table of the most sensitive muscles
and writes OUT/sensitivity.csv (every muscle). A re-run reuses the finished jobs.

    python crates/manus-py/examples/sensitivity_fmax.py [--samples 500] [--out study-fmax]
        [--sequential]        # without Dask, in this process
"""
import argparse
import random

import numpy as np

import manus
from manus import batch

SEED = 20261215


def spearman(x, y):
    rx = np.argsort(np.argsort(x))
    ry = np.argsort(np.argsort(y))
    if np.std(rx) == 0 or np.std(ry) == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--out", default="study-fmax")
    ap.add_argument("--sequential", action="store_true")
    args = ap.parse_args()
    muscles = manus.Model.default().muscle_names
    jobs, factors = [], []
    for k in range(args.samples):
        rng = random.Random(SEED + k)
        f = {m: round(rng.uniform(0.8, 1.2), 4) for m in muscles}
        factors.append([f[m] for m in muscles])
        ops = ", ".join(f'Scale(muscle: "{m}", factor: {v})' for m, v in f.items())
        jobs.append({"name": f"sample{k:04d}", "motion": "open-close", "operations": f"[{ops}]", "seed": SEED + k})
    table = batch.run(jobs, args.out, client="sequential" if args.sequential else None)
    ok = table["status"] != "failed"
    print(f"{ok.sum()} of {len(table)} samples simulated ({(table['status'] == 'resumed').sum()} from an earlier run)")
    factors = np.array(factors)[ok.to_numpy()]
    rows = []
    for i, m in enumerate(muscles):
        peak = table.loc[ok, f"peak_force_n.{m}"].to_numpy()
        mean = float(np.mean(peak))
        cv = float(np.std(peak) / mean) if mean > 0 else 0.0
        rho = [spearman(factors[:, j], peak) for j in range(len(muscles))]
        j = int(np.argmax(np.abs(rho)))
        rows.append((m, mean, cv, muscles[j], rho[j], rho[i]))
    with open(f"{args.out}/sensitivity.csv", "w") as f:
        f.write("muscle,mean_peak_force_n,cv,most_influential_factor,spearman,spearman_own_factor\n")
        for r in rows:
            f.write(f"{r[0]},{r[1]:.3f},{r[2]:.4f},{r[3]},{r[4]:.3f},{r[5]:.3f}\n")
    reserves = table.loc[ok, "frames_with_reserves"]
    print(f"frames with reserves: {reserves.min()}-{reserves.max()} (median {reserves.median():.0f}) of 201")
    print("\n| muscle | mean peak force [N] | CV | most influential f_max | Spearman | own f_max |")
    print("|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: -r[2])[:12]:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]:.3f} | {r[3]} | {r[4]:+.2f} | {r[5]:+.2f} |")


if __name__ == "__main__":
    main()
