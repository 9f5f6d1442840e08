#!/usr/bin/env python3
"""Reference trajectories from ANDES for the PSS/E imports (issue 26).

Runs ANDES (pip package `andes`, version printed in each CSV header) on the shipped
RAW + DYR cases in data/psse/andes/ and writes, per case, next to this script:

  <case>_pf.csv      ANDES's power flow: bus, vm [pu], va [rad]
  <case>_fault.csv   rotor angles delta [rad] of every machine vs t [s] after a bus fault

Settings (stated in each CSV header as well):
- The DYR's ANDES-only `'Toggle'` records (line trips) are removed: the only event is a
  three-phase fault at one bus (ANDES `Fault`: tf = 1.0 s, tc = 1.1 s, rf = 0, xf = 1e-4 pu,
  ANDES's default fault reactance), run to 10 s.
- Loads: ANDES's defaults, i.e. `PQ.config.pq2z = 1`, p2z = q2z = 1: every PQ load is
  converted to constant impedance at the power-flow voltage when the simulation starts.
- Integration: ANDES's implicit trapezoidal method (`TDS.config.method = trapezoid`)
  with a fixed step of 1 ms (`tstep = 0.001`, `fixt = 1`, `shrinkt = 0`) and a Newton
  tolerance of 1e-8 (`tol`), instead of the defaults tstep = 1/30 s and tol = 1e-4.
- Everything else ANDES's defaults (`default_config=True`): GENROU as ANDES implements
  it, machines' network source impedance and saturation as ANDES does.
- Operating point: ANDES's power flow, which holds every PV bus at its machines' VS
  (`PV.config.pv2pq = 0`) and ignores the RAW's stored solution. For IEEE 14 that is not
  the stored point (the machines at buses 2, 3, 6, 8 are at QT there): compare with
  excite's `RawCase::network_at_set_points()`, whose power flow agrees with
  <case>_pf.csv to 1.5e-8 pu (IEEE 14) and 8.3e-7 pu (Kundur; crates/grid/tests/psse.rs).
- Rows: every 6th step plus the steps at the event instants (< 2000 rows).

  --time-npcc   also time ANDES with its defaults (tstep 1/30 s, tol 1e-4) on NPCC with
                the same fault: the whole process (python start to exit) and the
                time-domain simulation alone.

Run from the repository root:
  python3 -m venv /work/venv-andes && /work/venv-andes/bin/pip install andes
  /work/venv-andes/bin/python tests/reference/andes/run_andes.py [--time-npcc]
"""

import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
DATA = os.path.join(ROOT, "data", "psse", "andes")

# case name -> (raw, dyr, fault bus)
CASES = {
    "kundur": ("kundur.raw", "kundur_full.dyr", 8),
    "ieee14": ("ieee14.raw", "ieee14.dyr", 4),
}


def dyr_without_toggles(dyr):
    """A temporary copy of the DYR without ANDES's 'Toggle' event records."""
    with open(os.path.join(DATA, dyr)) as f:
        lines = [ln for ln in f if "'Toggle'" not in ln]
    tmp = tempfile.NamedTemporaryFile("w", suffix=".dyr", delete=False)
    tmp.writelines(lines)
    tmp.close()
    return tmp.name


def load(raw, dyr, fault_bus, tight):
    import andes

    andes.config_logger(stream_level=40)
    dyr_tmp = dyr_without_toggles(dyr)
    ss = andes.load(
        os.path.join(DATA, raw),
        addfile=dyr_tmp,
        setup=False,
        no_output=True,
        default_config=True,
    )
    os.unlink(dyr_tmp)
    ss.add("Fault", dict(bus=fault_bus, tf=1.0, tc=1.1, rf=0.0, xf=1e-4))
    ss.setup()
    ss.TDS.config.tf = 10.0
    if tight:
        ss.TDS.config.tstep = 0.001
        ss.TDS.config.fixt = 1
        ss.TDS.config.shrinkt = 0
        ss.TDS.config.tol = 1e-8
    ss.TDS.config.no_tqdm = 1
    return ss


def machine_names(ss):
    """G<bus>-<id> per GENROU/GENCLS device, in ANDES's order. ANDES drops the RAW's
    machine id; every machine of these cases has id 1 and a bus of its own (checked)."""
    names, deltas = [], []
    for model in (ss.GENROU, ss.GENCLS):
        for k in range(model.n):
            names.append("G%s-1" % model.bus.v[k])
            deltas.append(model.delta.a[k])
    assert len(set(names)) == len(names), names
    return names, deltas


def run_case(case, andes_version):
    raw, dyr, bus = CASES[case]
    ss = load(raw, dyr, bus, tight=True)
    ss.PFlow.run()
    with open(os.path.join(HERE, case + "_pf.csv"), "w") as f:
        f.write("# ANDES %s power flow of data/psse/andes/%s (Newton, tol %g)\n"
                % (andes_version, raw, ss.PFlow.config.tol))
        f.write("bus,vm,va_rad\n")
        for k, idx in enumerate(ss.Bus.idx.v):
            f.write("%s,%.10f,%.10f\n" % (idx, ss.Bus.v.v[k], ss.Bus.a.v[k]))
    t0 = time.perf_counter()
    ss.TDS.run()
    elapsed = time.perf_counter() - t0
    ts = ss.dae.ts
    t = ts.t
    names, cols = machine_names(ss)
    keep = [i for i in range(len(t))
            if i % 6 == 0 or i == len(t) - 1
            or any(abs(t[i] - e) < 1e-9 for e in (1.0, 1.1))
            or (i > 0 and abs(t[i] - t[i - 1]) < 1e-12)]
    out = os.path.join(HERE, case + "_fault.csv")
    with open(out, "w") as f:
        f.write("# ANDES %s: data/psse/andes/%s + %s ('Toggle' records removed); "
                "three-phase fault at bus %d (rf 0, xf 1e-4 pu) 1.0-1.1 s; loads to constant "
                "impedance (PQ pq2z=1, ANDES default); trapezoid, fixed step %g s, Newton tol %g; "
                "every 6th step and the event steps; delta in rad\n"
                % (andes_version, raw, dyr, bus, ss.TDS.config.tstep, ss.TDS.config.tol))
        f.write("t," + ",".join(names) + "\n")
        for i in keep:
            row = [ts.x[i, c] for c in cols]
            f.write("%.6f," % t[i] + ",".join("%.9f" % v for v in row) + "\n")
    print("%s: %d machines, %d steps, %d rows written (%s), TDS %.2f s, exit code %s"
          % (case, len(names), len(t), len(keep), os.path.relpath(out, ROOT), elapsed,
             ss.exit_code))


def time_npcc():
    """ANDES with its defaults on NPCC, bus fault 1.0-1.1 s, 10 s."""
    code = (
        "import sys, time; sys.path.insert(0, %r)\n"
        "import run_andes as r\n"
        "ss = r.load('npcc.raw', 'npcc_full.dyr', 30, tight=False)\n"
        "ss.PFlow.run(); t0 = time.perf_counter(); ss.TDS.run()\n"
        "print('TDS %%.3f s, %%d steps, exit %%s' %% (time.perf_counter() - t0, len(ss.dae.ts.t), ss.exit_code))\n"
        % HERE
    )
    for _ in range(3):
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        print("npcc (ANDES defaults): whole process %.2f s; %s" % (wall, res.stdout.strip()
              or res.stderr.strip()[-300:]))


def main():
    import andes

    for case in CASES:
        run_case(case, andes.__version__)
    if "--time-npcc" in sys.argv:
        time_npcc()


if __name__ == "__main__":
    main()
