#!/usr/bin/env python3
"""Instructions per frame, per stage, of `manus bench` under callgrind.

Callgrind counts instructions, not seconds: the same binary and inputs give the same counts
whatever else the machine is doing, so before/after comparisons of a change are exact where
wall-clock medians move 10-40 % between runs. Only `Simulator::step` is counted (model loading and
the motion's compilation are not), over the warm-up pass and one timed pass.

    python3 tools/perf/stage_instructions.py [--bin target/release/manus] [-- bench options]

e.g. `-- --motion pinch` or `-- --model hand42`. Needs valgrind (callgrind_annotate comes with it).
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

# (label, function whose inclusive count is the stage); the rest of `step` (copying the frame's
# answers, the clocks) is reported as "other".
STAGES = [
    ("forward kinematics", "manus_kinematics::forward"),
    ("muscle paths + R", "manus_kinematics::path::muscle_paths"),
    ("inverse dynamics", "manus_kinematics::dynamics::inverse_dynamics"),
    ("passive moments", "manus_kinematics::passive::passive_torques"),
    ("force bounds", "manus::sim::simulate::fill_bounds"),
    ("static optimisation", "manus_optim::stage::StaticStage::solve"),
    ("activation/strain", "manus_optim::activation::activation_strain"),
]
STEP = "manus::sim::simulate::Simulator::step"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default="target/release/manus")
    ap.add_argument("rest", nargs="*", help="options for `manus bench` (after --)")
    args = ap.parse_args()
    if not os.path.exists(args.bin):
        sys.exit(f"{args.bin} not found: build it with `cargo build --release -p manus`")
    header, frames = None, None
    counts = {}
    with tempfile.TemporaryDirectory() as tmp:
        # One run per stage, each counting only inside that function (--toggle-collect): exact
        # inclusive counts, where callgrind_annotate's per-file entries of inlined code would
        # be counted twice. A function inlined everywhere has no entry and counts 0.
        for fn in [STEP] + [f for _, f in STAGES]:
            out = os.path.join(tmp, "callgrind.out")
            cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                   f"--toggle-collect={fn}", args.bin, "bench", "--passes", "1",
                   "--no-clarabel", *args.rest]
            try:
                run = subprocess.run(cmd, capture_output=True, text=True, check=True)
            except FileNotFoundError:
                sys.exit("valgrind is not installed (Debian: apt-get install valgrind)")
            except subprocess.CalledProcessError as e:
                sys.exit(f"{' '.join(cmd)} failed:\n{e.stdout}{e.stderr}")
            m = re.search(r"Collected : (\d+)", run.stderr)
            if not m:
                sys.exit(f"no instruction count in valgrind's output:\n{run.stderr}")
            counts[fn] = int(m.group(1))
            if header is None:
                header = run.stdout.splitlines()[0]
                m = re.search(r"(\d+) frames", header)
                if not m:
                    sys.exit(f"unexpected bench output: {header}")
                # One timed pass plus the warm-up pass.
                frames = 2 * int(m.group(1))
    total = counts[STEP]
    if total == 0:
        sys.exit("nothing counted in Simulator::step (was the binary built with symbols?)")
    print(header)
    print(f"instructions per frame over {frames} frames (callgrind, Simulator::step only)")
    rest = total
    for label, fn in STAGES:
        n = counts[fn]
        if n == 0:
            print(f"{label:<22} {'(inlined)':>12}")
            continue
        rest -= n
        print(f"{label:<22} {n / frames:>12,.0f}")
    print(f"{'other':<22} {rest / frames:>12,.0f}")
    print(f"{'whole frame':<22} {total / frames:>12,.0f}")

if __name__ == "__main__":
    main()
