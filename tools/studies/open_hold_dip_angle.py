#!/usr/bin/env python3
"""How the index's open-hold co-contraction depends on the DIP angle the movement prescribes.

hand38 (`manus model export --format ron`) with the four DIP ranges opened to -17 deg (MyoArm's
range ends at 0; the DIPs' joint stops move with the range's end to -17 deg, so at every d
below the DIPs rest on none; the PIPs' stay at 0), and open-close with every DIP of the open posture (and the base posture) at d deg;
for each d, `manus simulate` and the activations at t = 0 (the open hold) of EIP, PI1, FDP2 and
EDC, EIP's largest, EDC's mean over the opening and the closing phases, and the frames with
reserves. fixtures/models/README.md ("The index at the open hold") quotes its output.

Run from the repository root after `cargo build --release -p manus`; standard library only.
Not used by the tests.
"""
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

MANUS = Path("target/release/manus")
ANGLES = [0, -2, -4, -6, -8, -10]
OPENED = -0.3  # rad, the DIP ranges' new lower end (-17 deg)


def activations(path):
    text = path.read_text().split("endheader")[1].strip().splitlines()
    header = text[0].split("\t")
    rows = [list(map(float, line.split("\t"))) for line in text[1:]]
    return {name: [r[k] for r in rows] for k, name in enumerate(header)}


def exported_hand38(prefix):
    """A scratch folder and hand38's spec as text (`manus model export --format ron`)."""
    if not MANUS.exists():
        sys.exit(f"{MANUS} is missing: run `cargo build --release -p manus` first")
    work = Path(tempfile.mkdtemp(prefix=prefix))
    model = work / "hand38.ron"
    subprocess.run([str(MANUS), "model", "export", "--format", "ron", "--out", str(model)],
                   check=True, capture_output=True)
    return work, model.read_text()


def main():
    work, spec = exported_hand38("open_hold_dip_")
    model = work / "hand38_open_dip.ron"
    for finger in range(2, 6):
        spec, n = re.subn(r'(name: "md%d_flexion",.*?range: \()0\.0,' % finger,
                          r"\g<1>%s," % OPENED, spec, count=1, flags=re.S)
        if n != 1:
            sys.exit(f"md{finger}_flexion's range not found in the exported spec")
    model.write_text(spec)
    motion = Path("fixtures/motions/open-close.ron").read_text()
    print("DIP [deg]  EIP(0)  PI1(0)  FDP2(0)  EDC(0)  EIP max  EDC opening  EDC closing  "
          "reserve frames")
    for d in ANGLES:
        dips = "".join(f'      "md{k}_flexion": {d}.0,\n' for k in range(2, 6))
        text = re.sub(r'"open": \{\s*\},', '"open": {\n' + dips + "    },", motion)
        text = text.replace("base: {", "base: {\n" + dips, 1)
        path = work / f"open_close_{-d}.ron"
        path.write_text(text)
        out = work / f"out_{-d}"
        subprocess.run([str(MANUS), "simulate", "--model", str(model), "--motion", str(path),
                        "--out", str(out)], check=True, capture_output=True)
        a = activations(out / "activations.sto")
        t = a["time"]
        mean = lambda lo, hi: (lambda v: sum(v) / len(v))(  # noqa: E731
            [e for e, s in zip(a["EDC"], t) if lo <= s <= hi])
        summary = json.loads((out / "summary.json").read_text())
        print(f"{d:9d}  {a['EIP'][0]:6.2f}  {a['PI1'][0]:6.2f}  {a['FDP2'][0]:7.2f}  "
              f"{a['EDC'][0]:6.2f}  {max(a['EIP']):7.2f}  {mean(1.0, 1.7):11.3f}  "
              f"{mean(0.3, 1.0):11.3f}  {summary['frames_with_reserves']}")


if __name__ == "__main__":
    main()
