#!/usr/bin/env python3
"""Where should the opponensplasty pulley be? A sweep of its position, ranked by the thumb
function it restores.

The built-in opponensplasty (fixtures/transfers/opponensplasty.ron: low median nerve palsy,
APB and OPP disabled; FDS4 rerouted around a pulley at the pisiform to APB's insertion,
tensioned at optimal fibre length) with the pulley moved over a grid of positions in the
pisiform's frame around FCU's pisiform site (1, 3, -10) mm: x and z each from -8 to +8 mm in
steps of 4 (25 positions). Each position is a batch job on the pinch; the lesion alone and the
intact hand are the references. Restored function is measured by the reserve torque the
thumb still needs: the sum over its four DoF (cmc_abduction, cmc_flexion, mp_flexion,
ip_flexion) of the largest |reserve| over the movement [mN m] (0 in a hand whose muscles
make the pinch). The pulley is a point on the pisiform's frame: no check keeps it out of bone,
and positions far from the pisiform stand for a pulley the surgeon could not make there.

    python crates/manus-py/examples/opponensplasty_sweep.py [--out study-opponensplasty]
        [--sequential]
"""
import argparse

from manus import batch

THUMB = ["cmc_abduction", "cmc_flexion", "mp_flexion", "ip_flexion"]
LESION = 'Disable(muscle: "APB"), Disable(muscle: "OPP")'
SITE = (1.0, 3.0, -10.0)  # FCU-P4 on the pisiform [mm]


def transfer(pos_mm):
    x, y, z = (v / 1000.0 for v in pos_mm)
    # As `manus transfer` applies a procedure: the surgery on the intact model, then the
    # lesion (the transfer joins APB's path, which the lesion then removes).
    return (
        "["
        'Transfer((donor: "FDS4", recipient: "APB", cut: Some(Site("FDS4-P2")), join: Some(Site("APB-P3")), '
        f'via: [(name: "pulley", body: Some("pisiform"), pos: Some(({x}, {y}, {z})))])), '
        f'Tension((muscle: "FDS4", strain: 0.0)), {LESION}]'
    )


def thumb_reserve(row):
    """Sum over the thumb's DoF of the largest |reserve| [mN m]; a DoF whose reserves all
    stayed below the threshold has no column (NaN in the table) and counts 0."""
    total = 0.0
    for d in THUMB:
        v = row.get(f"reserve.{d}", float("nan"))
        if v == v:
            total += 1e3 * v
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="study-opponensplasty")
    ap.add_argument("--sequential", action="store_true")
    args = ap.parse_args()
    jobs = [
        {"name": "intact", "motion": "pinch"},
        {"name": "lesioned", "motion": "pinch", "operations": f"[{LESION}]"},
    ]
    offsets = [-8, -4, 0, 4, 8]
    for dx in offsets:
        for dz in offsets:
            pos = (SITE[0] + dx, SITE[1], SITE[2] + dz)
            jobs.append({"name": f"pulley_x{dx}_z{dz}", "motion": "pinch", "operations": transfer(pos)})
    table = batch.run(jobs, args.out, client="sequential" if args.sequential else None)
    failed = table[table["status"] == "failed"]
    for name, row in failed.iterrows():
        print(f"{name}: failed: {row['error']}")
    done = table[table["status"] != "failed"].copy()
    done["thumb_reserve_mNm"] = [thumb_reserve(r) for _, r in done.iterrows()]
    print(f"thumb reserve (sum of the largest |reserve| over {', '.join(THUMB)}):")
    print(f"  intact {done.loc['intact', 'thumb_reserve_mNm']:.1f} mN m, lesioned {done.loc['lesioned', 'thumb_reserve_mNm']:.1f} mN m")
    sweep = done.drop(index=["intact", "lesioned"]).sort_values("thumb_reserve_mNm")
    lesioned = done.loc["lesioned", "thumb_reserve_mNm"]
    print("\n| rank | pulley offset from FCU's pisiform site (x, z) [mm] | thumb reserve [mN m] | restored | FDS4 peak activation | frames with reserves |")
    print("|---|---|---|---|---|---|")
    for k, (name, row) in enumerate(sweep.iterrows(), start=1):
        dx, dz = name.split("_")[1][1:], name.split("_")[2][1:]  # pulley_x<dx>_z<dz>
        restored = 1.0 - row["thumb_reserve_mNm"] / lesioned if lesioned > 0 else float("nan")
        print(f"| {k} | {dx}, {dz} | {row['thumb_reserve_mNm']:.1f} | {100 * restored:.0f}% | {row['peak_activation.FDS4']:.2f} | {row['frames_with_reserves']} |")
    sweep.to_csv(f"{args.out}/ranking.csv")


if __name__ == "__main__":
    main()
