"""The data of the report's figure `case3_delta.svg` from Python.

The figure: case 3 of the paper's design (line 15–16 opened at 10 s, reclosed at
10.12 s), the rotor angle relative to the centre of inertia, δ − δ_COI [°], of each
controlled machine, one curve per controller variant of the report. This script runs
the same variants through `excite.Study.run`, writes the curves to
`OUT/case3_delta.csv` (`t`, then `<label>.<machine>` in degrees) and prints, per variant,
the largest |δ − δ_COI| of each machine and the verdict.

With `--check REPORT`, every curve is compared with the report's own data,
`REPORT/data/case3/<label>/trajectory.csv` (written by `excite report`: the traces the
figure is drawn from, `<G>.delta_coi` in rad beside `dw`, `vt`, `efd`, `vc`, `pe`,
written with 7 significant digits, `t` with 9), to the last digit written: each value of
this run rounded to those digits must be the report's, and the script exits 1 on any
difference. A `--quick` report ends
its runs 2 s after the last event: give the same `--t-end` (12.12 for case 3).

    python python/examples/figure_case3_delta.py [--design designs/paper.toml]
        [--t-end T] [--out DIR] [--check REPORT]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import excite


def rounded(x: np.ndarray, digits: int) -> np.ndarray:
    """Each value correctly rounded to `digits` significant digits (as written)."""
    return np.array([float(f"{v:.{digits - 1}e}") for v in x])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--design", default="designs/paper.toml")
    ap.add_argument("--case", default="case3")
    ap.add_argument("--t-end", type=float, help="end of the runs [s] (default: the case's)")
    ap.add_argument("--out", default=".")
    ap.add_argument("--check", metavar="REPORT", help="a report folder of `excite report` to compare with")
    args = ap.parse_args()

    study = excite.Study(args.design)
    machines = study.controlled_machines()
    columns: dict[str, np.ndarray] = {}
    t_ref = None
    failures = 0
    print(f"{args.case} of `{study.name}`: δ − δ_COI of {', '.join(machines)} per variant")
    for label in study.variants():
        run = study.run(case=args.case, controller=label, t_end=args.t_end)
        arr = run.arrays()
        if t_ref is None:
            t_ref = arr["t"]
            columns["t"] = t_ref
        elif not np.array_equal(arr["t"], t_ref):
            print(f"{label}: its rows are not the first run's (another event grid)", file=sys.stderr)
            return 1
        coi = run.coi()
        peaks = []
        for m in machines:
            rel = np.degrees(arr[f"{m}.delta"] - coi)
            columns[f"{label}.{m}"] = rel
            peaks.append(f"{m} {np.max(np.abs(rel)):7.2f}°")
        verdict = "stable" if run.summary["stable"] else "unstable"
        print(f"  {label:<26} max |δ − δ_COI|: {', '.join(peaks)}   {verdict}")
        if args.check:
            path = Path(args.check) / "data" / args.case / label / "trajectory.csv"
            import pandas as pd

            ref = pd.read_csv(path)
            same = len(ref) == len(arr["t"]) and np.array_equal(ref["t"].to_numpy(), rounded(arr["t"], 9))
            for c in ref.columns[1:] if same else []:
                name, sig = c.rsplit(".", 1)
                ours = arr[f"{name}.delta"] - coi if sig == "delta_coi" else arr[c]
                if not np.array_equal(ref[c].to_numpy(), rounded(ours, 7)):
                    print(f"{label}: {c} differs from {path}", file=sys.stderr)
                    same = False
            if not same:
                print(f"{label}: differs from {path}", file=sys.stderr)
                failures += 1
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = ",".join(columns)
    table = np.column_stack(list(columns.values()))
    np.savetxt(out / f"{args.case}_delta.csv", table, delimiter=",", header=header, comments="", fmt="%.17g")
    print(f"wrote {out / f'{args.case}_delta.csv'} ({table.shape[0]} rows, {table.shape[1] - 1} curves)")
    if args.check:
        n = len(study.variants())
        print(f"check against {args.check}: {n - failures} of {n} runs equal the report's data")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
