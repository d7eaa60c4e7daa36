#!/usr/bin/env python3
"""The peer segments of issue 10: one jittered sample in each cell of an m×m×m grid over
(Sf, Sb) ∈ [lo, hi]² and l ∈ [0, l_max], in random order (m = 46: 97,336 segments).

    python3 bench/peer/make_segments.py LO HI L_MAX OUT.csv [--m 46] [--seed 10]

Plain Python, reproducible from the seed (the same rows on every machine).
`fits::streams::peer` is the same design in f32 for the benches.
"""

import argparse
import random


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("lo", type=float)
    ap.add_argument("hi", type=float)
    ap.add_argument("l_max", type=float)
    ap.add_argument("out")
    ap.add_argument("--m", type=int, default=46)
    ap.add_argument("--seed", type=int, default=10)
    a = ap.parse_args()
    rnd = random.Random(a.seed)
    m, span = a.m, a.hi - a.lo
    rows = [
        (a.lo + span * (i + rnd.random()) / m, a.lo + span * (j + rnd.random()) / m,
         a.l_max * (k + rnd.random()) / m)
        for k in range(m) for j in range(m) for i in range(m)
    ]
    rnd.shuffle(rows)
    with open(a.out, "w") as f:
        f.write(f"# issue 10 peer segments: {m}^3 stratified over [{a.lo}, {a.hi}]^2 x "
                f"[0, {a.l_max}], shuffled, seed {a.seed}\nsf,sb,l\n")
        for r in rows:
            f.write("%r,%r,%r\n" % r)


if __name__ == "__main__":
    main()
