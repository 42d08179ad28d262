#!/usr/bin/env python3
"""How EIP's peak at the release into the open hold depends on the DIP angles open-close asks for.

open-close's postures (fixtures/motions/open-close.ron) set each finger's DIP to 0.50 of its
PIP at close_1 (15 / 30 deg), 0.62 at close_2 (40 / 65) and 0.68 in the fist (60 / 88). Near full
extension the DIP then moves at half the PIP's speed, and the joints' damping asks the index for
DIP extension at about 0.4-0.55 of its PIP extension (t = 1.60-1.64 s), less than any hood
muscle makes per newton (EDC and EIP 0.66, PI1 0.50, hand38's extensor mechanism): only FDP2
can take the difference back, and each newton of it flexes the MCP and PIP too, so EIP, PI1,
DI1 and FDP2 co-contract, EIP to 0.88 (0.96 before the index MCP stopped counting its flexors'
passive force twice). The free-motion linkage hand38's dorsal band assumes is DIP = 2/3 PIP
(Rijpkema & Girard 1991, not read here).

This script writes open-close with every finger's DIP at r x its PIP in the three flexed
postures, for several r, and runs `manus simulate` on each (hand38, default configuration);
the first rows are the fixture as it is and the fixture stopping at each posture (the motion
format's `through` removed, the fixtures' timing until 2026-12-22). For each it prints EIP's
largest activation and when, PI1's largest, EDC's mean while the hand opens and closes, and
the frames with reserves. fixtures/models/README.md ("The release into the open hold") quotes
its output. A study of the input, not a change to the fixture.

Run from the repository root after `cargo build --release -p manus`; standard library only.
Not used by the tests.
"""
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from open_hold_dip_angle import MANUS, activations  # noqa: E402

FIXTURE = Path("fixtures/motions/open-close.ron")
FLEXED = {"close_1", "close_2", "close_3_fist"}
RATIOS = [0.5, 0.6, 2 / 3, 0.75]


def with_dip_ratio(text, ratio):
    """The fixture with md<n> = ratio x pm<n> in the flexed postures."""
    out, posture, pip = [], None, {}
    for line in text.splitlines():
        m = re.match(r'\s*"(\w+)": \{', line)
        if m:
            posture = m.group(1)
        m = re.match(r'\s*"pm(\d)_flexion": ([0-9.]+),', line)
        if m and posture in FLEXED:
            pip[(posture, m.group(1))] = float(m.group(2))
        m = re.match(r'(\s*)"md(\d)_flexion": ([0-9.]+),', line)
        if m and posture in FLEXED:
            line = f'{m.group(1)}"md{m.group(2)}_flexion": {ratio * pip[(posture, m.group(2))]!r},'
        out.append(line)
    return "\n".join(out) + "\n"


def run(text, work, label):
    motion = work / f"{label}.ron"
    motion.write_text(text)
    out = work / label
    subprocess.run([str(MANUS), "simulate", "--motion", str(motion), "--out", str(out)],
                   check=True, capture_output=True)
    a = activations(out / "activations.sto")
    t = a["time"]
    mean = lambda lo, hi: (lambda v: sum(v) / len(v))(  # noqa: E731
        [e for e, s in zip(a["EDC"], t) if lo - 1e-9 <= s < hi - 1e-9])
    k = max(range(len(t)), key=lambda i: a["EIP"][i])
    reserves = json.loads((out / "summary.json").read_text())["frames_with_reserves"]
    print(f"{label:<28s} {a['EIP'][k]:7.3f} ({t[k]:.2f})  {max(a['PI1']):7.3f}  "
          f"{mean(1.0, 1.7):11.3f}  {mean(0.3, 1.0):11.3f}  {reserves:8d}")


def main():
    if not MANUS.exists():
        sys.exit(f"{MANUS} is missing: run `cargo build --release -p manus` first")
    fixture = FIXTURE.read_text()
    if ", through: true" not in fixture:
        sys.exit(f"{FIXTURE} has no `through` phases: this study expects the fixture of 2026-12-22")
    work = Path(tempfile.mkdtemp(prefix="dip_pip_ratio_"))
    print("open-close                   EIP max (t [s])  PI1 max  EDC opening  EDC closing  reserves")
    run(fixture, work, "fixture")
    run(fixture.replace(", through: true", ""), work, "fixture, stopping")
    for r in RATIOS:
        run(with_dip_ratio(fixture, r), work, f"DIP = {r:.2f} PIP")


if __name__ == "__main__":
    main()
