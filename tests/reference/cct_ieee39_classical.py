#!/usr/bin/env python3
"""Independent reference: critical clearing time (CCT) of a bolted three-phase
fault at bus 16 of the IEEE 39-bus (New England) system, classical machine model.

This script is written from scratch in Python (numpy + scipy). It does NOT use,
read or port any of the project's Rust code; it only reads the data files

    designs/ieee39/case39.m      MATPOWER v2 case (bus, gen, branch; baseMVA 100)
    designs/ieee39/machines.csv  machine data (H_s [s] and xd_p [pu] on 100 MVA, D)

Model (Sauer & Pai / Anderson & Fouad classical multimachine model)
-------------------------------------------------------------------
1. AC power flow by Newton-Raphson in polar coordinates, flat start. Slack = the
   bus of type 3 in the case file (holds Vg and angle 0), PV buses hold Vg and the
   gen-table Pg (several gens on one bus are summed), PQ buses carry Pd + jQd.
   Generator reactive limits are NOT enforced. Branches: MATPOWER pi model with
   off-nominal tap (ratio 0 -> 1) and phase shift at the from end, line charging
   b split half at each end; bus shunts (Gs + jBs)/baseMVA.
2. Loads become constant admittances y = (Pd - jQd)/|V|^2 at the power-flow voltage.
3. Each generator: S = its power-flow output, I = conj(S/V), E = V + j x'd I
   (constant magnitude), Pm = Re(S).
4. Y-bus (with load admittances) + one internal node per machine connected
   through 1/(j x'd) to its terminal bus; Kron reduction onto the internal nodes.
   Pe_i = Re(E_i conj((Y_red E)_i)).
5. Swing: d(delta_i)/dt = dw_i,  d(dw_i)/dt = w0/(2 H_i) (Pm_i - Pe_i) - D_i/(2H_i) dw_i
   with w0 = 2*pi*60 rad/s, dw in rad/s (D = 0 in the data file; checked).
6. Fault: bolted three-phase fault at bus 16 applied at t = 1.0 s (bus 16 is grounded,
   i.e. removed from the network before the Kron reduction of the fault-on
   matrix), cleared at t = 1.0 + d with the post-fault network equal to the
   pre-fault network (no line opened).
7. Horizon t = 6.0 s. "Unstable" when max over pairs |delta_i - delta_j| >= 180 deg
   at any time after the fault onset ("pairwise" criterion); alternative "COI"
   criterion: max_i |delta_i - delta_COI| >= 180 deg, delta_COI = sum H delta / sum H.
8. scipy solve_ivp (DOP853, rtol = atol = 1e-10, max_step = 0.01 s), restarted
   exactly at the fault application and clearing instants; a terminal event
   stops the run at the instability crossing.
9. Bisection on d in [0.01, 1.0] s down to a bracket of 1e-5 s.

Run from the repository root:  python3 tests/reference/cct_ieee39_classical.py
(add --horizons to also print the CCT for horizons of 3, 4, 5, 10 and 20 s after
the fault; the 5-s CCT is set by a late, multi-swing crossing close to t = 6 s, so it
is sensitive to the horizon.)
"""

import csv
import os
import re
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
CASE = os.path.join(ROOT, "designs", "ieee39", "case39.m")
MACH = os.path.join(ROOT, "designs", "ieee39", "machines.csv")

W0 = 2.0 * np.pi * 60.0  # rad/s
T_FAULT = 1.0            # s
T_END = T_FAULT + 5.0    # s
FAULT_BUS = 16
RTOL = ATOL = 1e-10
MAX_STEP = 0.01
METHOD = "DOP853"


# --------------------------------------------------------------------------- data
def read_matpower(path):
    """Parse baseMVA and the bus / gen / branch matrices of a MATPOWER v2 file."""
    txt = open(path).read()
    txt = re.sub(r"%[^\n]*", "", txt)  # strip comments
    base = float(re.search(r"mpc\.baseMVA\s*=\s*([0-9.eE+-]+)", txt).group(1))

    def table(name):
        m = re.search(r"mpc\.%s\s*=\s*\[(.*?)\];" % name, txt, re.S)
        rows = [r.strip() for r in m.group(1).split(";")]
        return np.array([[float(v) for v in r.split()] for r in rows if r])

    return base, table("bus"), table("gen"), table("branch")


def read_machines(path):
    with open(path) as f:
        lines = [l for l in f if l.strip() and not l.lstrip().startswith("#")]
    return list(csv.DictReader(lines))


# --------------------------------------------------------------------------- network
def build_ybus(base, bus, branch):
    nb = bus.shape[0]
    idx = {int(b): k for k, b in enumerate(bus[:, 0])}
    Y = np.zeros((nb, nb), dtype=complex)
    for br in branch:
        if br[10] == 0:  # status
            continue
        f, t = idx[int(br[0])], idx[int(br[1])]
        r, x, b = br[2], br[3], br[4]
        tap = br[8] if br[8] != 0 else 1.0
        tc = tap * np.exp(1j * np.deg2rad(br[9]))
        ys = 1.0 / complex(r, x)
        ytt = ys + 1j * b / 2.0
        Y[f, f] += ytt / (tc * np.conj(tc))
        Y[t, t] += ytt
        Y[f, t] += -ys / np.conj(tc)
        Y[t, f] += -ys / tc
    Y[np.arange(nb), np.arange(nb)] += (bus[:, 4] + 1j * bus[:, 5]) / base
    return Y, idx


def power_flow(Y, base, bus, gen, idx, tol=1e-12, itmax=30):
    """Newton-Raphson power flow (polar), flat start. Returns complex V."""
    nb = bus.shape[0]
    btype = bus[:, 1].astype(int)
    Sd = (bus[:, 2] + 1j * bus[:, 3]) / base
    Sg = np.zeros(nb, dtype=complex)
    Vset = np.ones(nb)
    for g in gen:
        if g[7] <= 0:
            continue
        k = idx[int(g[0])]
        Sg[k] += (g[1] + 1j * g[2]) / base
        Vset[k] = g[5]
    Ssp = Sg - Sd  # only P of PV, and P,Q of PQ are used
    slack = np.where(btype == 3)[0]
    pv = np.where(btype == 2)[0]
    pq = np.where(btype == 1)[0]
    assert len(slack) == 1
    pvpq = np.r_[pv, pq]

    Vm = np.where(btype == 1, 1.0, Vset)
    Va = np.zeros(nb)
    for it in range(itmax):
        V = Vm * np.exp(1j * Va)
        mis = V * np.conj(Y @ V) - Ssp
        F = np.r_[mis[pvpq].real, mis[pq].imag]
        if np.max(np.abs(F)) < tol:
            break
        # MATPOWER-style complex derivatives
        Ibus = Y @ V
        dV = np.diag(V)
        dS_dVa = 1j * dV @ np.conj(np.diag(Ibus) - Y @ dV)
        dS_dVm = dV @ np.conj(Y @ np.diag(V / np.abs(V))) + np.diag(V / np.abs(V)) @ np.conj(np.diag(Ibus))
        J = np.block([
            [dS_dVa[np.ix_(pvpq, pvpq)].real, dS_dVm[np.ix_(pvpq, pq)].real],
            [dS_dVa[np.ix_(pq, pvpq)].imag, dS_dVm[np.ix_(pq, pq)].imag],
        ])
        dx = np.linalg.solve(J, -F)
        Va[pvpq] += dx[: len(pvpq)]
        Vm[pq] += dx[len(pvpq):]
    else:
        raise RuntimeError("power flow did not converge")
    V = Vm * np.exp(1j * Va)
    S_inj = V * np.conj(Y @ V)
    mis = S_inj - Ssp
    maxmis = max(np.max(np.abs(mis[pvpq].real)), np.max(np.abs(mis[pq].imag)))
    return V, S_inj, it, maxmis, slack[0]


# --------------------------------------------------------------------------- machines
def setup():
    base, bus, gen, branch = read_matpower(CASE)
    mach = read_machines(MACH)
    Y, idx = build_ybus(base, bus, branch)
    V, S_inj, nit, maxmis, slack = power_flow(Y, base, bus, gen, idx)
    nb = bus.shape[0]
    Sd = (bus[:, 2] + 1j * bus[:, 3]) / base
    S_gen_bus = S_inj + Sd  # total generation per bus

    names = [m["gen"] for m in mach]
    mbus = np.array([idx[int(m["bus"])] for m in mach])
    H = np.array([float(m["H_s"]) for m in mach])
    D = np.array([float(m["D"]) for m in mach])
    xdp = np.array([float(m["xd_p"]) for m in mach])
    assert len(set(mbus)) == len(mbus), "one machine per bus expected"
    gen_buses = set(idx[int(g[0])] for g in gen if g[7] > 0)
    assert gen_buses == set(mbus), "machines.csv buses differ from the gen table"

    Sg = S_gen_bus[mbus]
    Vt = V[mbus]
    I = np.conj(Sg / Vt)
    E = Vt + 1j * xdp * I
    Pm = Sg.real

    # augmented admittance matrix: buses 0..nb-1, internal nodes nb..nb+ng-1
    ng = len(mach)
    yload = np.conj(Sd) / np.abs(V) ** 2  # (Pd - jQd)/|V|^2
    Yaug = np.zeros((nb + ng, nb + ng), dtype=complex)
    Yaug[:nb, :nb] = Y + np.diag(yload)
    for i in range(ng):
        y = 1.0 / (1j * xdp[i])
        k, g = mbus[i], nb + i
        Yaug[k, k] += y
        Yaug[g, g] += y
        Yaug[k, g] -= y
        Yaug[g, k] -= y

    def kron(grounded=()):
        keep_b = [k for k in range(nb) if k not in grounded]
        gi = list(range(nb, nb + ng))
        Ygg = Yaug[np.ix_(gi, gi)]
        Ygb = Yaug[np.ix_(gi, keep_b)]
        Ybg = Yaug[np.ix_(keep_b, gi)]
        Ybb = Yaug[np.ix_(keep_b, keep_b)]
        return Ygg - Ygb @ np.linalg.solve(Ybb, Ybg)

    Ypre = kron()
    Yflt = kron(grounded=(idx[FAULT_BUS],))
    return dict(base=base, bus=bus, gen=gen, V=V, nit=nit, maxmis=maxmis,
                slack_bus=int(bus[slack, 0]), names=names, mbus=mbus, H=H, D=D,
                xdp=xdp, Sg=Sg, E=E, Pm=Pm, Ypre=Ypre, Yflt=Yflt, idx=idx)


# --------------------------------------------------------------------------- dynamics
def make_rhs(Yr, Emag, Pm, H, D):
    n = len(H)
    c = W0 / (2.0 * H)

    def rhs(t, x):
        d, w = x[:n], x[n:]
        E = Emag * np.exp(1j * d)
        Pe = (E * np.conj(Yr @ E)).real
        return np.r_[w, c * (Pm - Pe) - D / (2.0 * H) * w]

    return rhs


def pe(Yr, E):
    return (E * np.conj(Yr @ E)).real


def make_event(criterion, H):
    n = len(H)
    Hs = H / H.sum()

    if criterion == "pairwise":
        def ev(t, x):
            d = x[:n]
            return np.pi - (d.max() - d.min())
    elif criterion == "coi":
        def ev(t, x):
            d = x[:n]
            return np.pi - np.max(np.abs(d - Hs @ d))
    else:
        raise ValueError(criterion)
    ev.terminal = True
    ev.direction = -1
    return ev


def simulate(m, d_clear, criterion="pairwise", dense=False):
    """Return (unstable, t_cross, list of solve_ivp solutions)."""
    n = len(m["H"])
    Emag = np.abs(m["E"])
    x = np.r_[np.angle(m["E"]), np.zeros(n)]
    stages = [(0.0, T_FAULT, m["Ypre"]),
              (T_FAULT, T_FAULT + d_clear, m["Yflt"]),
              (T_FAULT + d_clear, T_END, m["Ypre"])]
    ev = make_event(criterion, m["H"])
    sols = []
    for k, (t0, t1, Yr) in enumerate(stages):
        if t1 <= t0:
            continue
        sol = solve_ivp(make_rhs(Yr, Emag, m["Pm"], m["H"], m["D"]), (t0, t1), x,
                        method=METHOD, rtol=RTOL, atol=ATOL, max_step=MAX_STEP,
                        events=ev if k > 0 else None, dense_output=dense)
        if sol.status < 0:
            raise RuntimeError(sol.message)
        sols.append(sol)
        if k > 0 and sol.status == 1:  # terminal event: instability
            return True, float(sol.t_events[0][0]), sols
        x = sol.y[:, -1]
    return False, None, sols


def cct(m, criterion, lo=0.01, hi=1.0, tol=1e-5):
    u_lo = simulate(m, lo, criterion)[0]
    u_hi = simulate(m, hi, criterion)[0]
    assert not u_lo, "unstable at the low end of the bracket"
    assert u_hi, "stable at the high end of the bracket"
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if simulate(m, mid, criterion)[0]:
            hi = mid
        else:
            lo = mid
    return lo, hi


def max_swing_vs(m, d_clear, ref=0, step=1e-4):
    """Over t in [0, T_END] (sampled every `step` s on the dense output):
    a) max_i |delta_i - delta_ref| (deg), and
    b) max_i |(delta_i - delta_ref) - (delta_i - delta_ref)(t=0)| (deg), i.e. the
       excursion of the relative angle from its pre-fault value.
    Returns ((a, t_a, machine_a), (b, t_b, machine_b), unstable)."""
    unstable, tc, sols = simulate(m, d_clear, "pairwise", dense=True)
    n = len(m["H"])
    d0 = np.angle(m["E"])
    rel0 = d0 - d0[ref]
    best = [(0.0, None, None), (0.0, None, None)]
    for sol in sols:
        ts = np.unique(np.r_[np.arange(sol.t[0], sol.t[-1], step), sol.t[-1], sol.t])
        y = sol.sol(ts)
        rel = y[:n] - y[ref]
        for j, dev in enumerate((np.abs(rel), np.abs(rel - rel0[:, None]))):
            i, k = np.unravel_index(int(np.argmax(dev)), dev.shape)
            if dev[i, k] > best[j][0]:
                best[j] = (dev[i, k], ts[k], i)
    (a, ta, ia), (b, tb, ib) = best
    return (np.rad2deg(a), ta, ia), (np.rad2deg(b), tb, ib), unstable


def scan(m, criterion, ds):
    return [simulate(m, d, criterion)[0] for d in ds]


# --------------------------------------------------------------------------- main
def main():
    global T_END
    t_start = time.time()
    np.set_printoptions(linewidth=140)
    m = setup()
    n = len(m["H"])
    print("IEEE 39-bus, classical model, bolted 3-ph fault at bus %d (independent Python reference)" % FAULT_BUS)
    print("Power flow: slack bus %d, %d NR iterations, max mismatch %.3e pu"
          % (m["slack_bus"], m["nit"], m["maxmis"]))
    # comparison with the Vm/Va stored in the case file
    bus = m["bus"]
    V = m["V"]
    print("  vs case file: max |dVm| = %.2e pu, max |dVa| = %.2e deg"
          % (np.max(np.abs(np.abs(V) - bus[:, 7])),
             np.max(np.abs(np.rad2deg(np.angle(V)) - bus[:, 8]))))
    print("  D column of machines.csv:", m["D"], "(all zero: %s)" % np.all(m["D"] == 0))
    print("\n  gen  bus    P[pu]      Q[pu]      |V|       |E|      delta0[deg]  H     x'd")
    for i in range(n):
        b = int(bus[m["mbus"][i], 0])
        print("  %-4s %3d  %9.5f  %9.5f  %8.5f  %8.5f  %10.4f  %6.1f  %.4f"
              % (m["names"][i], b, m["Sg"][i].real, m["Sg"][i].imag, abs(V[m["mbus"][i]]),
                 abs(m["E"][i]), np.rad2deg(np.angle(m["E"][i])), m["H"][i], m["xdp"][i]))
    # Q limits check (informational only: limits are not enforced)
    base = m["base"]
    for g in m["gen"]:
        k = m["idx"][int(g[0])]
        q = m["Sg"][list(m["mbus"]).index(k)].imag * base
        if q > g[3] + 1e-6 or q < g[4] - 1e-6:
            print("  note: gen at bus %d Q = %.1f MVAr outside [%.0f, %.0f] (not enforced)"
                  % (int(g[0]), q, g[4], g[3]))
        p = m["Sg"][list(m["mbus"]).index(k)].real * base
        if p > g[8] + 1e-6:
            print("  note: gen at bus %d P = %.1f MW above Pmax = %.0f" % (int(g[0]), p, g[8]))

    rhs0 = make_rhs(m["Ypre"], np.abs(m["E"]), m["Pm"], m["H"], m["D"])
    x0 = np.r_[np.angle(m["E"]), np.zeros(n)]
    acc = rhs0(0.0, x0)[n:]
    print("\nInitial equilibrium: max |Pm - Pe| = %.3e pu, max |dw/dt| = %.3e rad/s^2"
          % (np.max(np.abs(m["Pm"] - pe(m["Ypre"], m["E"]))), np.max(np.abs(acc))))
    assert np.max(np.abs(acc)) < 1e-9

    print("\nIntegrator: %s rtol=atol=%g max_step=%g s; fault at t=%.1f s, horizon t=%.1f s"
          % (METHOD, RTOL, MAX_STEP, T_FAULT, T_END))

    # coarse monotonicity scan (stable/unstable vs clearing duration)
    ds = np.round(np.arange(0.01, 1.0001, 0.01), 10)
    for crit in ("pairwise", "coi"):
        res = scan(m, crit, ds)
        first_u = next(d for d, u in zip(ds, res) if u)
        later_s = [d for d, u in zip(ds, res) if not u and d > first_u]
        print("Scan d=0.01..1.00 step 0.01 (%s): first unstable d = %.2f s; stable after that: %s"
              % (crit, first_u, later_s if later_s else "none"))

    for crit in ("pairwise", "coi"):
        lo, hi = cct(m, crit)
        _, tc_hi, _ = simulate(m, hi, crit)
        print("\nCCT (%s criterion): %.5f s   bracket: stable at %.6f s, unstable at %.6f s (width %.1e)"
              % (crit, 0.5 * (lo + hi), lo, hi, hi - lo))
        print("  at d = %.6f s the 180 deg crossing occurs at t = %.4f s" % (hi, tc_hi))

    # Rust tool's bracket, checked with this model
    for d in (0.15253, 0.15309):
        u, tc, _ = simulate(m, d, "pairwise")
        print("d = %.5f s (pairwise): %s%s" % (d, "UNSTABLE" if u else "stable",
                                               " (cross at t=%.4f s)" % tc if u else ""))

    (a, ta, ia), (b, tb, ib), u = max_swing_vs(m, 0.1, ref=0)
    g1 = m["names"][0]
    print("\nd = 0.1 s (%s):" % ("unstable" if u else "stable"))
    print("  max over t of max_i |delta_i - delta_%s|             = %.4f deg (%s, t = %.4f s)"
          % (g1, a, m["names"][ia], ta))
    print("  max over t of max_i |(delta_i - delta_%s) - value at t=0| = %.4f deg (%s, t = %.4f s)"
          % (g1, b, m["names"][ib], tb))

    if "--horizons" in sys.argv:
        # sensitivity of the CCT to the simulation horizon (not part of the spec)
        t_end_spec = T_END
        for T in (3.0, 4.0, 5.0, 10.0, 20.0):
            T_END = T_FAULT + T
            lo, hi = cct(m, "pairwise")
            lo2, hi2 = cct(m, "coi")
            print("horizon %4.1f s after fault: CCT pairwise [%.6f, %.6f] s, COI [%.6f, %.6f] s"
                  % (T, lo, hi, lo2, hi2))
        T_END = t_end_spec
    print("\nRun time: %.1f s" % (time.time() - t_start))


if __name__ == "__main__":
    sys.exit(main())
