#!/usr/bin/env python3
"""ANDES reference for excite's voltage-dependent loads on the classical IEEE 39-bus system.

Builds the ANDES system from excite's own data files (no ANDES test case is used):
  - network:  /work/main/designs/ieee39/case39.m   (MATPOWER v2, parsed here)
  - machines: /work/main/designs/ieee39/machines.csv (H_s, D, xd_p on the 100 MVA base)
and runs, for each load model (A: constant power, B: constant current) and each fault
(a three-phase fault at bus 16 from 1.00 s to 1.05 s, no line opened, either through
z = j0.05 pu or "bolted" z = j1e-4 pu), a 5-s simulation with GENCLS machines
(M = 2H, D, xd1 = x'_d, ra = 0, Sn = 100 MVA), no exciters, no governors.

Writes into this script's folder:
  powerflow_andes.csv                      bus, vm, va_rad (ANDES power flow)
  ieee39_classical_<load>[_<fault>].csv    t, G2..G10 delta_i - delta_1 [rad]
  full/andes_<load>_<fault>.csv            t, every machine's delta [rad], omega [pu],
                                           Pe, Qe [pu], bus |V| of 16 and 30..39 and a
                                           few others, P into monitored lines [MW]
Usage: /work/venv-andes/bin/python ieee39_loads.py
"""
import csv
import math
import os
import re
import sys

import numpy as np
import andes

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
CASE = os.path.join(REPO, "designs/ieee39/case39.m")
MACH = os.path.join(REPO, "designs/ieee39/machines.csv")
SLACK_BUS = 39          # designs/paper.toml [system] slack_bus
FN = 60.0               # [system] frequency_hz
T_FAULT, T_CLEAR, T_END = 1.0, 1.05, 5.0
TSTEP = 5e-4            # fixed trapezoidal step [s]
TOL = 1e-10             # Newton tolerance of each step
OUT_DT = 0.01
REC_BUSES = [16, 15, 17, 19, 21, 24, 4, 8, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
# ANDES's Line computes its series admittance as 1/((r + 1e-8) + j(x + 1e-8)) (a
# regularization in andes/models/line/line.py); excite uses 1/(r + jx). False: ANDES as
# is (the deliverables); True: r and x passed 1e-8 smaller, to check that this offset
# is the whole power-flow difference (pf_check.py).
EXACT_Z = False
MON_LINES = [(15, 16), (16, 17), (16, 19), (16, 21), (16, 24)]

LOADS = {
    # name: (p2p, p2i, p2z, q2q, q2i, q2z)
    "constant_power": (1.0, 0.0, 0.0, 1.0, 0.0, 0.0),
    "constant_current": (0.0, 1.0, 0.0, 0.0, 1.0, 0.0),
}
FAULTS = {
    # name: (rf, xf) in pu on the 100 MVA base
    "x005": (0.0, 0.05),
    "bolted": (0.0, 1e-4),
}


def read_matpower(path):
    """Minimal MATPOWER v2 reader: baseMVA, bus, gen, branch matrices."""
    text = open(path).read()
    text = re.sub(r"%.*", "", text)

    def matrix(name):
        m = re.search(r"mpc\." + name + r"\s*=\s*\[(.*?)\];", text, re.S)
        rows = []
        for line in m.group(1).split(";"):
            vals = line.split()
            if vals:
                rows.append([float(v) for v in vals])
        return np.array(rows)

    base = float(re.search(r"mpc\.baseMVA\s*=\s*([0-9.eE+-]+)", text).group(1))
    return base, matrix("bus"), matrix("gen"), matrix("branch")


def read_machines(path):
    rows = [l for l in open(path) if l.strip() and not l.lstrip().startswith("#")]
    rd = csv.DictReader(rows)
    return {int(r["bus"]): r for r in rd}


def build(load, fault):
    base, bus, gen, branch = read_matpower(CASE)
    assert base == 100.0
    mach = read_machines(MACH)
    ss = andes.System(default_config=True)
    for b in bus:
        ss.add("Bus", dict(idx=int(b[0]), name=f"Bus{int(b[0])}", Vn=b[9],
                           v0=b[7], a0=math.radians(b[8])))
        if b[2] != 0 or b[3] != 0:
            ss.add("PQ", dict(idx=f"PQ{int(b[0])}", bus=int(b[0]), Vn=b[9],
                              p0=b[2] / base, q0=b[3] / base))
        if b[4] != 0 or b[5] != 0:
            ss.add("Shunt", dict(bus=int(b[0]), Vn=b[9], g=b[4] / base, b=b[5] / base))
    vn = {int(b[0]): b[9] for b in bus}
    for k, br in enumerate(branch):
        if br[10] == 0:
            continue
        f, t = int(br[0]), int(br[1])
        tap = br[8] if br[8] != 0 else 1.0
        ss.add("Line", dict(idx=f"L{f}-{t}", bus1=f, bus2=t, Vn1=vn[f], Vn2=vn[t],
                            r=br[2] - 1e-8 * EXACT_Z, x=br[3] - 1e-8 * EXACT_Z,
                            b=br[4], tap=tap,
                            phi=math.radians(br[9]), trans=int(br[8] != 0)))
    for g in gen:
        gb = int(g[0])
        assert g[6] == base  # mBase = 100: machine base = system base
        common = dict(idx=f"SG{gb}", bus=gb, Vn=vn[gb], Sn=base, p0=g[1] / base,
                      q0=g[2] / base, v0=g[5], qmax=99.0, qmin=-99.0,
                      pmax=99.0, pmin=-99.0)
        if gb == SLACK_BUS:
            ab = [b for b in bus if int(b[0]) == gb][0]
            ss.add("Slack", dict(common, a0=math.radians(ab[8])))
        else:
            ss.add("PV", common)
        m = mach[gb]
        ss.add("GENCLS", dict(idx=m["gen"], name=m["gen"], bus=gb, gen=f"SG{gb}",
                              Sn=base, Vn=vn[gb], fn=FN,
                              M=2.0 * float(m["H_s"]), D=float(m["D"]),
                              ra=0.0, xl=0.0, xd1=float(m["xd_p"])))
    rf, xf = FAULTS[fault]
    ss.add("Fault", dict(bus=16, tf=T_FAULT, tc=T_CLEAR, rf=rf, xf=xf))
    ss.setup()
    # loads: shares after the power flow; no low-voltage conversion in the power flow
    p2p, p2i, p2z, q2q, q2i, q2z = LOADS[load]
    c = ss.PQ.config
    c.p2p, c.p2i, c.p2z, c.q2q, c.q2i, c.q2z = p2p, p2i, p2z, q2q, q2i, q2z
    c.pq2z = 0
    ss.PV.config.pv2pq = 0
    ss.PFlow.config.tol = 1e-12
    ss.PFlow.config.max_iter = 50
    return ss


def line_p_mw(ss, V, A, f, t, base=100.0):
    """Active power into line f-t at bus f [MW] (pi model, no taps on these lines)."""
    ln = ss.Line
    i = ln.idx2uid(f"L{f}-{t}")
    z = complex(ln.r.v[i], ln.x.v[i])
    ys = 1.0 / z
    bsh = ln.b.v[i] / 2.0
    tap = ln.tap.v[i] * np.exp(1j * ln.phi.v[i])
    vf = V[f] * np.exp(1j * A[f])
    vt = V[t] * np.exp(1j * A[t])
    i_f = (ys + 1j * bsh) / abs(tap) ** 2 * vf - ys / np.conj(tap) * vt
    return (vf * np.conj(i_f)).real * base


def run(load, fault):
    ss = build(load, fault)
    ok = ss.PFlow.run()
    assert ok and ss.PFlow.converged, "power flow failed"
    pf = {int(ss.Bus.idx.v[i]): (ss.Bus.v.v[i], ss.Bus.a.v[i]) for i in range(ss.Bus.n)}
    td = ss.TDS.config
    td.tf = T_END
    td.tstep = TSTEP
    td.fixt = 1
    td.shrinkt = 0
    td.tol = TOL
    td.max_iter = 50
    td.honest = 1
    td.no_tqdm = 1
    ss.TDS.run()
    ts = ss.dae.ts
    t = np.asarray(ts.t)
    ok = ss.exit_code == 0 and abs(t[-1] - T_END) < 1e-9
    gens = list(ss.GENCLS.idx.v)
    order = sorted(range(len(gens)), key=lambda i: int(gens[i][1:]))  # G1, G2, ..., G10
    gens = [gens[i] for i in order]
    dx = np.asarray(ts.x)[:, ss.GENCLS.delta.a[order]]
    wx = np.asarray(ts.x)[:, ss.GENCLS.omega.a[order]]
    y = np.asarray(ts.y)
    pe = y[:, ss.GENCLS.Pe.a[order]]
    qe = y[:, ss.GENCLS.Qe.a[order]]
    buses = [int(b) for b in ss.Bus.idx.v]
    vb = y[:, ss.Bus.v.a]
    ab = y[:, ss.Bus.a.a]
    # 0.01-s grid. ANDES lands a step on each event instant and then goes on from there,
    # so its samples are not on the grid: delta is interpolated by cubic Hermite with its
    # exact derivative d(delta)/dt = 2*pi*fn*(omega - 1) (error O(h^4)), omega linearly
    # within a step; algebraic variables (V, Pe) linearly within a step, and at an exact
    # sample time the first sample stored at that time is used.
    grid = np.round(np.arange(0.0, t[-1] + 1e-9, OUT_DT), 10)
    wb = 2 * np.pi * FN
    ddx = wb * (wx - 1.0)

    def interp(tg, arr, deriv=None):
        k = np.nonzero(np.abs(t - tg) < 1e-12)[0]
        if len(k):
            return arr[k[0]]
        j = np.searchsorted(t, tg) - 1          # t[j] < tg < t[j+1]
        h = t[j + 1] - t[j]
        s = (tg - t[j]) / h
        if deriv is None:
            return (1 - s) * arr[j] + s * arr[j + 1]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return h00 * arr[j] + h10 * h * deriv[j] + h01 * arr[j + 1] + h11 * h * deriv[j + 1]

    G = lambda arr, d=None: np.array([interp(tg, arr, d) for tg in grid])
    return dict(ss=ss, ok=ok, pf=pf, t=grid, gens=gens, delta=G(dx, ddx), omega=G(wx),
                pe=G(pe), qe=G(qe), buses=buses, v=G(vb), a=G(ab),
                t_raw=t, delta_raw=dx, v_raw=vb, a_raw=ab)


def write_outputs(r, load, fault, main):
    g = r["gens"]
    assert g[0] == "G1"
    name = f"ieee39_classical_{load}" + ("" if main else f"_{fault}") + ".csv"
    with open(os.path.join(HERE, name), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t"] + [f"{gi}.delta_minus_G1_rad" for gi in g[1:]])
        for k, tg in enumerate(r["t"]):
            w.writerow([f"{tg:.2f}"] + [f"{r['delta'][k, j] - r['delta'][k, 0]:.10g}"
                                        for j in range(1, len(g))])
    os.makedirs(os.path.join(HERE, "full"), exist_ok=True)
    bidx = {b: i for i, b in enumerate(r["buses"])}
    with open(os.path.join(HERE, "full", f"andes_{load}_{fault}.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        hdr = ["t"]
        for gi in g:
            hdr += [f"{gi}.delta", f"{gi}.omega_pu", f"{gi}.pe", f"{gi}.qe"]
        hdr += [f"bus{b}.v" for b in REC_BUSES]
        hdr += [f"line.{f}-{t}.p_mw" for f, t in MON_LINES]
        w.writerow(hdr)
        for k, tg in enumerate(r["t"]):
            V = {b: r["v"][k, i] for b, i in bidx.items()}
            A = {b: r["a"][k, i] for b, i in bidx.items()}
            row = [f"{tg:.2f}"]
            for j in range(len(g)):
                row += [f"{x:.12g}" for x in (r["delta"][k, j], r["omega"][k, j],
                                               r["pe"][k, j], r["qe"][k, j])]
            row += [f"{V[b]:.12g}" for b in REC_BUSES]
            row += [f"{line_p_mw(r['ss'], V, A, f, t):.12g}" for f, t in MON_LINES]
            w.writerow(row)
    return name


def main():
    andes.config_logger(stream_level=30)
    print("ANDES", andes.__version__)
    only = sys.argv[1:]
    pf_written = False
    for fault in FAULTS:
        for load in LOADS:
            if only and f"{load}_{fault}" not in only:
                continue
            try:
                r = run(load, fault)
            except Exception as e:  # report, go on with the other runs
                print(f"{load} / {fault}: FAILED: {e!r}")
                continue
            if not pf_written:
                with open(os.path.join(HERE, "powerflow_andes.csv"), "w", newline="") as fh:
                    w = csv.writer(fh)
                    w.writerow(["bus", "vm_pu", "va_rad"])
                    for b, (vm, va) in sorted(r["pf"].items()):
                        w.writerow([b, f"{vm:.15g}", f"{va:.15g}"])
                pf_written = True
            if not r["ok"]:
                print(f"{load} / {fault}: TDS did not reach {T_END} s "
                      f"(stopped at t = {r['t_raw'][-1]:.4f} s, exit code {r['ss'].exit_code})")
                continue
            name = write_outputs(r, load, fault, main=(fault == "x005"))
            print(f"{load} / {fault}: ok -> {name}")


if __name__ == "__main__":
    main()
