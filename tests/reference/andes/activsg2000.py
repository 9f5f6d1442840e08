"""ANDES on designs/activsg2000 (issue 25 item 5): the same case, machines and fault.

ANDES (pip package `andes`, 2.0.0 here) reads designs/activsg2000/case_ACTIVSg2000.m
itself; this script adds one GENCLS per in-service generator by excite's rule
`machines = "classical-default"` (crates/sim/src/machine_table.rs):
S_n = max(MBASE or baseMVA, |PG + j QG|), M = 2 H with H = 5 s on S_n, xd1 = 0.3 pu on
S_n, D = 0, ra = 0 — and the case's fault: a three-phase fault at bus 2002 from 1.0 s to
1.1 s (ANDES `Fault`, rf = 0, xf = 1e-4 pu: ANDES needs a fault reactance, excite's
fault is bolted), run to 10 s. Loads: ANDES's defaults (PQ p2z = q2z = 1: constant
impedance at the power-flow voltage, as excite's `[loads]` default).

It prints ANDES's times (the whole script up to the end of the run, the power flow, the
time-domain simulation) with ANDES's default integration (trapezoid, fixed step 1/30 s,
Newton tol 1e-4). Measured here (docs/large-systems.md): 156 s in all — about 5 s to
load and set up, power flow 0.13 s, and the run stops at t = 2.51 s ("time step reduced
to zero") after 151 s.

Run from the repository root:
  /work/venv-andes/bin/python tests/reference/andes/activsg2000.py
"""

import os
import re
import time

T_START = time.perf_counter()

import andes  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
CASE = os.path.join(ROOT, "designs", "activsg2000", "case_ACTIVSg2000.m")
FAULT_BUS = 2002
H, XD1 = 5.0, 0.3


def gen_table(path):
    txt = re.sub(r"%[^\n]*", "", open(path).read())
    base = float(re.search(r"mpc\.baseMVA\s*=\s*([0-9.eE+-]+)", txt).group(1))
    m = re.search(r"mpc\.gen\s*=\s*\[(.*?)\];", txt, re.S)
    rows = [[float(v) for v in r.split()] for r in m.group(1).split(";") if r.strip()]
    return base, np.array(rows)


def main():
    andes.config_logger(stream_level=40)
    base, gen = gen_table(CASE)
    ss = andes.load(CASE, setup=False, no_output=True, default_config=True)
    static = {}
    for mdl in (ss.PV, ss.Slack):
        for k in range(mdl.n):
            static[mdl.idx.v[k]] = (mdl.bus.v[k], mdl.u.v[k])
    # ANDES numbers the static generators 1.. in the case's gen order (checked: bus).
    names, count = [], {}
    for k, row in enumerate(gen):
        bus = int(row[0])
        count[bus] = count.get(bus, 0) + 1
        idx = k + 1
        assert static[idx][0] == bus, (idx, static[idx], bus)
        if row[7] <= 0:
            continue
        mbase = row[6] if row[6] > 0 else base
        sn = max(mbase, np.hypot(row[1], row[2]))
        name = "G%d-%d" % (bus, count[bus])
        names.append(name)
        ss.add("GENCLS", dict(idx=name, bus=bus, gen=idx, Sn=sn, M=2 * H, D=0.0,
                              xd1=XD1, ra=0.0))
    ss.add("Fault", dict(bus=FAULT_BUS, tf=1.0, tc=1.1, rf=0.0, xf=1e-4))
    ss.setup()
    ss.TDS.config.tf = 10.0
    ss.TDS.config.no_tqdm = 1
    # ANDES's own stability check (a rotor-angle spread above 180 degrees) stops the run
    # at once: the case's pre-fault angles already spread wider than that.
    ss.TDS.config.criteria = 0
    t0 = time.perf_counter()
    ss.PFlow.run()
    t_pf = time.perf_counter() - t0
    t0 = time.perf_counter()
    ss.TDS.run()
    t_tds = time.perf_counter() - t0
    ts = ss.dae.ts
    print("ANDES %s, %s: %d GENCLS, power flow %.3f s (converged %s), TDS %.3f s, "
          "%d steps, exit code %s; whole script so far %.2f s"
          % (andes.__version__, "defaults",
             ss.GENCLS.n, t_pf, ss.PFlow.converged, t_tds, len(ts.t), ss.exit_code,
             time.perf_counter() - T_START))


if __name__ == "__main__":
    main()
