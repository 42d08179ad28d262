#!/usr/bin/env python3
"""How the paper's claims that fail on hand38 depend on the finger joints' passive damping.

EIP peaks at the release into the open hold of open-close and pinch (t = 1.60-1.66 s; 0.88 and
0.83 since the index MCP's passive moment stopped counting its flexors twice, 0.96 and 0.92
since the hand closes and opens in one stroke each, 1.0 before), where the fingers still
move at up to 2-3 rad/s and Kamper et al. 2002's viscous term (B = 0.0142, 0.0105, 0.0081 N m
s/rad at the index MCP, PIP and DIP, identified from angular perturbations; fingers 3-5 scaled
to their size) asks the fingers for fast extension. This script exports hand38 (`manus model
export --format ron`), scales the damping of every joint's passive element by a factor (1 is the
model), runs `manus simulate` on open-close and pinch, and prints for each factor: EIP's largest
activation and when, EDC's mean while the hand opens and while it closes (the paper: active
while opening, above its closing level), the pinch's largest activation and which muscle, and
the frames with reserves. fixtures/models/README.md ("Joint stops", and "The release into the
open hold" since the strokes) quotes its output. A study of the input, not a change to the
model.

Run from the repository root after `cargo build --release -p manus`; standard library only.
Not used by the tests.
"""
import json
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from open_hold_dip_angle import MANUS, activations, exported_hand38  # noqa: E402

FACTORS = [1.0, 0.5, 0.25, 0.0]


def simulate(model, motion, out):
    subprocess.run([str(MANUS), "simulate", "--model", str(model), "--motion", motion,
                    "--out", str(out)], check=True, capture_output=True)
    return activations(out / "activations.sto"), json.loads((out / "summary.json").read_text())


def main():
    work, spec = exported_hand38("damping_scale_")
    # A passive element's damping is a number; a joint's own (MuJoCo-style) damping is None in
    # hand38, and the bands' is 0.
    pattern = re.compile(r"(\bdamping: )([0-9.eE+-]+),")
    if not pattern.search(spec):
        sys.exit("no passive damping found in the exported spec")
    print("damping x  EIP max (t [s])  EDC opening  EDC closing  pinch largest     reserve frames")
    for factor in FACTORS:
        model = work / f"hand38_damping_{factor}.ron"
        model.write_text(pattern.sub(lambda m: f"{m.group(1)}{float(m.group(2)) * factor!r},", spec))
        a, oc = simulate(model, "open-close", work / f"oc_{factor}")
        t = a["time"]
        mean = lambda lo, hi: (lambda v: sum(v) / len(v))(  # noqa: E731
            [e for e, s in zip(a["EDC"], t) if lo - 1e-9 <= s < hi - 1e-9])
        k = max(range(len(t)), key=lambda i: a["EIP"][i])
        p, pinch = simulate(model, "pinch", work / f"pinch_{factor}")
        muscle, peak = max(((m, max(v)) for m, v in p.items() if m != "time"), key=lambda x: x[1])
        print(f"{factor:9.2f}  {a['EIP'][k]:7.3f} ({t[k]:.2f})  {mean(1.0, 1.7):11.3f}  "
              f"{mean(0.3, 1.0):11.3f}  {muscle:>6s} {peak:.3f}      "
              f"{oc['frames_with_reserves']} / {pinch['frames_with_reserves']}")


if __name__ == "__main__":
    main()
