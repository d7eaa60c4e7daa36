#!/usr/bin/env python3
"""The side-by-side table of issue 10 from `bench/peer/run.sh`'s OUT/rounds.csv.

    python3 bench/peer/table.py [OUT=results/peer]

For each TF and VTK integrator: VTK's throughput (median over the rounds) and RMSE, and
the ptbench configuration with at most VTK's RMSE whose median per-round speed ratio is
highest. A round's ratio divides the two figures of that round, taken seconds apart (VTK's
twice, before and after ptbench's, as their geometric mean), so it cancels most of this
VM's drift in one-core speed between minutes; the table gives
its median and its range over the rounds. "held out" is the same without the selection's
luck: for each round, the configuration that is best on the other rounds, and its ratio
in this one (median and range over the rounds). Goal 1 of the issue asks for 5x: a row is
marked "met" when the held-out median ratio is at least 5, and "all rounds" when its
smallest is too (with one round, the plain ratio decides). Plain Python, no dependencies.
"""

import csv
import statistics
import sys
from collections import defaultdict

VTK_ORDER = ["homogeneous", "linear", "partial", "preintegration"]
VTK_LABEL = {
    "homogeneous": "homogeneous",
    "linear": "linear (knots worked around)",
    "partial": "partial pre-integration",
    "preintegration": "pre-integration 128²×256",
}
# ptbench's own counterpart of each VTK integrator, reported beside the best one.
COUNTERPART = {"homogeneous": "stein", "linear": "analytic", "partial": "partial",
               "preintegration": "preint3d-128x256"}
GOAL = 5.0


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "results/peer"
    path = f"{out}/rounds.csv"
    with open(path) as f:
        lines = f.readlines()
    header = [l.strip() for l in lines if l.startswith("#")]
    rows = list(csv.DictReader(l for l in lines if not l.startswith("#")))
    # speed[(tf, side, config)][round] and rmse[(tf, side, config)]
    # A figure given more than once in a round (VTK's side is timed before and after
    # ptbench's) counts as the geometric mean of its figures.
    runs = defaultdict(lambda: defaultdict(list))
    rmse = {}
    for r in rows:
        key = (r["tf"], r["side"], r["config"])
        runs[key][int(r["round"])].append(float(r["M_per_s"]))
        if r["rmse"]:
            rmse[key] = float(r["rmse"])
    speed = {k: {rd: statistics.geometric_mean(v) if min(v) > 0 else min(v)
                 for rd, v in by.items()} for k, by in runs.items()}
    tfs = list(dict.fromkeys(r["tf"] for r in rows))
    rounds = sorted({int(r["round"]) for r in rows})
    for h in header:
        print(h.lstrip("# "))
    print()
    print(f"One core each, M segments/s; ratio = median over {len(rounds)} rounds of the "
          "per-round ratio [smallest–largest]; held out = the same for the configuration "
          "chosen on the other rounds.\n")
    print("| TF | VTK integrator | VTK M/s | VTK RMSE | ptbench (≤ its RMSE) | M/s | RMSE "
          "| ratio | held out | 5× |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for tf in tfs:
        configs = [c for (t, s, c) in speed if t == tf and s == "ptbench"]
        for integ in VTK_ORDER:
            vkey = (tf, "vtk", integ)
            if vkey not in speed:
                continue
            vt = speed[vkey]

            def ratios(c):
                p = speed[(tf, "ptbench", c)]
                return [p[r] / vt[r] for r in rounds if r in p and r in vt and vt[r] > 0]

            def per_round(c):
                p = speed[(tf, "ptbench", c)]
                return {r: p[r] / vt[r] for r in rounds if r in p and r in vt and vt[r] > 0}

            ok = [c for c in configs if rmse.get((tf, "ptbench", c), 1e9) <= rmse[vkey]]
            best = max(ok, key=lambda c: statistics.median(ratios(c)), default=None)
            # Held out: the configuration chosen on the other rounds, timed in this one.
            # Choosing the best of several noisy configurations and reporting its ratio from
            # the same rounds favours whichever was lucky (stein at three texel counts, one
            # speed); this does not.
            held = []
            if best is not None and len(rounds) > 1:
                pr = {c: per_round(c) for c in ok}
                for r in rounds:
                    rest = {c: [v for rd, v in q.items() if rd != r] for c, q in pr.items()
                            if r in q}
                    rest = {c: v for c, v in rest.items() if v}
                    if rest:
                        pick = max(rest, key=lambda c: statistics.median(rest[c]))
                        held.append(pr[pick][r])
            cells = [tf, VTK_LABEL[integ], f"{statistics.median(vt.values()):.2f}",
                     f"{rmse[vkey]:.1e}"]
            if best is None:
                cells += ["none", "", "", "", "", "no"]
            else:
                q = ratios(best)
                med = statistics.median(q)
                name = f"`{best}`"
                own = COUNTERPART[integ]
                if own != best and own in ok:
                    qo = ratios(own)
                    name += f" (`{own}`: {statistics.median(qo):.1f}×)"
                verdict = "all rounds" if min(q) >= GOAL else ("met" if med >= GOAL else "no")
                if held:
                    hm = statistics.median(held)
                    held_cell = f"{hm:.1f}× [{min(held):.1f}–{max(held):.1f}]"
                    verdict = ("all rounds" if min(held) >= GOAL
                               else ("met" if hm >= GOAL else "no"))
                else:
                    held_cell = "–"
                cells += [name, f"{statistics.median(speed[(tf, 'ptbench', best)].values()):.2f}",
                          f"{rmse[(tf, 'ptbench', best)]:.1e}",
                          f"{med:.1f}× [{min(q):.1f}–{max(q):.1f}]", held_cell, verdict]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
