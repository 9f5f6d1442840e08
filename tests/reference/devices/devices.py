"""Reference trajectories of the PSS/E device models, integrated independently of excite.

Each model is written here from its reading of the PSS/E block diagram (PSS/E Program
Application Guide vol. II; IEEE Std 421.5 for the exciter blocks), as a hybrid system:
non-windup lags held at a limit while their input pushes beyond it, clamps of algebraic
signals, output cuts. scipy's DOP853 (rtol = atol = 1e-12) integrates each smooth piece;
its event location finds every switching, after which the modes change and a lag's state
is set to its bound. The inputs are the same prescribed signals as the Rust test
(crates/sim/tests/psse_devices.rs), which reads the CSV files written here:

    # switch,<t>,<limit>,<from>,<to>     (one comment line per switching)
    t,vt,dw,pe,out,<state names>...

Run: python3 tests/reference/devices/devices.py   (numpy, scipy; writes the CSVs next to it)
"""

import math
import os

import numpy as np
from scipy.integrate import solve_ivp

OMEGA0 = 2.0 * math.pi * 60.0
HERE = os.path.dirname(os.path.abspath(__file__))
FREE, UPPER, LOWER = "free", "upper", "lower"


# ---------------------------------------------------------------------------------------
# Inputs: pieces (t0, f(t) -> dict(vt, dvt, dw, pe)), each smooth, right-continuous jumps.
# ---------------------------------------------------------------------------------------


def const(vt=1.0, dw=0.0, pe=0.0):
    return lambda t: dict(vt=vt, dvt=0.0, dw=dw, pe=pe)


def sine(t0, vt0, amp, freq, dw=0.0, pe=0.0):
    """Vt = vt0 + amp·sin(2π f (t − t0))."""
    w = 2.0 * math.pi * freq
    return lambda t: dict(
        vt=vt0 + amp * math.sin(w * (t - t0)),
        dvt=amp * w * math.cos(w * (t - t0)),
        dw=dw,
        pe=pe,
    )


# ---------------------------------------------------------------------------------------
# Hybrid integration.
# ---------------------------------------------------------------------------------------


class Limit:
    """One limit's signals at an instant: kind 'lag' (state index) or 'clamp'."""

    def __init__(self, kind, x, u, lo, hi, rlo=None, rhi=None, state=None):
        self.kind, self.x, self.u, self.lo, self.hi = kind, x, u, lo, hi
        self.rlo = lo if rlo is None else rlo
        self.rhi = hi if rhi is None else rhi
        self.state = state


def guards(model, t, x, modes, inp):
    g = []
    for j in range(model.n_limits):
        lim = model.limit(j, x, modes, inp(t))
        if modes[j] == FREE:
            g += [lim.x - lim.hi, lim.lo - lim.x]
        elif modes[j] == UPPER:
            g += [lim.rhi - lim.u, -math.inf]
        else:
            g += [lim.u - lim.rlo, -math.inf]
    return g


def unsettled(model, t, x, modes, inp):
    """The limits whose mode the signals contradict (after a jump of the input): a held
    one whose input has left its release level, a free one at or beyond a bound with its
    input beyond the release level. [(limit, guard)]."""
    out = []
    for j in range(model.n_limits):
        lim = model.limit(j, x, modes, inp(t))
        if modes[j] == UPPER and lim.u < lim.rhi:
            out.append((j, 0))
        elif modes[j] == LOWER and lim.u > lim.rlo:
            out.append((j, 0))
        elif modes[j] == FREE and lim.x >= lim.hi and lim.u > lim.rhi - 1e-15:
            out.append((j, 0))
        elif modes[j] == FREE and lim.x <= lim.lo and lim.u < lim.rlo + 1e-15:
            out.append((j, 1))
    return out


def switch(model, t, x, modes, inp, which, log):
    """Apply the switchings of the guards in `which` [(limit, guard)]."""
    old = list(modes)
    for j, k in which:
        lim = model.limit(j, x, old, inp(t))
        if old[j] == FREE:
            new = UPPER if k == 0 else LOWER
        else:
            new = FREE
        if lim.kind == "lag":
            # The state takes the bound it is captured at or released from.
            bound = {UPPER: lim.hi, LOWER: lim.lo}
            x[lim.state] = bound.get(new, bound.get(old[j]))
        modes[j] = new
        log.append((t, j, old[j], new))


def simulate(model, x0, pieces, t_end, dt_out):
    x = np.array(x0, dtype=float)
    modes = [FREE] * model.n_limits
    log = []
    samples = []
    t_out = np.round(np.arange(0.0, t_end + 0.5 * dt_out, dt_out), 10)
    for k, (t0, f) in enumerate(pieces):
        t1 = pieces[k + 1][0] if k + 1 < len(pieces) else t_end
        inp = f
        # A jump of the input at t0 may cross a guard.
        for _ in range(4):
            which = unsettled(model, t0, x, modes, inp)
            if not which:
                break
            switch(model, t0, x, modes, inp, which, log)
        t = t0
        while t < t1 - 1e-13:
            ev = []
            for j in range(2 * model.n_limits):

                def e(tt, y, j=j, modes=tuple(modes)):
                    return guards(model, tt, y, list(modes), inp)[j]

                e.terminal = True
                e.direction = 1.0
                ev.append(e)
            sol = solve_ivp(
                lambda tt, y: model.rhs(y, modes, inp(tt)),
                (t, t1),
                x,
                method="DOP853",
                rtol=1e-12,
                atol=1e-12,
                max_step=0.005,
                events=ev,
                dense_output=True,
            )
            assert sol.status >= 0, sol.message
            t_stop = sol.t[-1]
            for ts in t_out[(t_out >= t - 1e-12) & (t_out < t_stop - 1e-12)]:
                if samples and abs(samples[-1][0] - ts) < 1e-12:
                    samples.pop()
                y = sol.sol(ts)
                samples.append((ts, inp(ts), model.out(y, modes, inp(ts)), y.copy()))
            x = sol.y[:, -1].copy()
            if sol.status == 1:
                hits = [(j // 2, j % 2) for j, te in enumerate(sol.t_events) if len(te)]
                switch(model, t_stop, x, modes, inp, hits, log)
            t = t_stop
    # The last sample at t_end.
    inp = pieces[-1][1]
    if samples and abs(samples[-1][0] - t_end) < 1e-12:
        samples.pop()
    samples.append((t_end, inp(t_end), model.out(x, modes, inp(t_end)), x.copy()))
    return samples, log


def write(name, model, samples, log):
    path = os.path.join(HERE, name + ".csv")
    with open(path, "w") as fh:
        fh.write(f"# {name}: {model.__class__.__name__}, written by devices.py\n")
        for t, j, a, b in log:
            fh.write(f"# switch,{float(t)!r},{j},{a},{b}\n")
        fh.write("t,vt,dw,pe,out," + ",".join(model.names) + "\n")
        for t, u, y, x in samples:
            vals = [t, u["vt"], u["dw"], u["pe"], y] + list(x)
            fh.write(",".join(repr(float(v)) for v in vals) + "\n")
    print(f"{name}: {len(samples)} rows, {len(log)} switchings")


def held(mode, x, lo, hi):
    return {FREE: x, UPPER: hi, LOWER: lo}[mode]


def lead_lag(x, u, t_lead, t_lag):
    """Output of (1 + s T_lead)/(1 + s T_lag) with state x (None: bypassed)."""
    return u if x is None else x + (t_lead / t_lag) * (u - x)


# ---------------------------------------------------------------------------------------
# Exciters.
# ---------------------------------------------------------------------------------------


def quad_sat(e1, se1, e2, se2):
    """(A, B) of SE(E)·E = B (E − A)² through the two points; SE1 = 0: none."""
    if se1 == 0.0:
        return 0.0, 0.0
    # Solve B (E1 − A)² = SE1 E1, B (E2 − A)² = SE2 E2 for A < E2 < E1 directly.
    r = math.sqrt(se1 * e1 / (se2 * e2))  # (E1 − A)/(E2 − A)
    a = (e1 - r * e2) / (1.0 - r)
    return a, se2 * e2 / (e2 - a) ** 2


class DcExciter:
    """IEEEX1, IEEET1, ESDC1A (constant VR limits) and EXDC2 (VR limits × Vt)."""

    def __init__(self, p, efd0, vt0, vt_scaled):
        self.p, self.vt_scaled = p, vt_scaled
        self.A, self.B = quad_sat(p["E1"], p["SE1"], p["E2"], p["SE2"])
        # PSS/E: KE = 0 in the data means KE such that VR0 = 0.
        self.ke = p["KE"] if p["KE"] != 0.0 else -self.sat(efd0) / efd0
        vr0 = self.ke * efd0 + self.sat(efd0)
        self.vref = vt0 + vr0 / p["KA"]
        self.names, x0 = [], []
        if p["TR"] > 0:
            self.names.append("vm")
            x0.append(vt0)
        if p["TB"] > 0:
            self.names.append("xll")
            x0.append(vr0 / p["KA"])
        self.names += ["vr", "efd", "xf"]
        x0 += [vr0, efd0, efd0]
        self.x0 = x0
        self.i = {n: k for k, n in enumerate(self.names)}
        self.n_limits = 1

    def sat(self, e):
        return self.B * (e - self.A) ** 2 if (self.B > 0 and e > self.A) else 0.0

    def bounds(self, u):
        s = u["vt"] if self.vt_scaled else 1.0
        return self.p["VRMIN"] * s, self.p["VRMAX"] * s

    def parts(self, x, u):
        p, i = self.p, self.i
        vm = x[i["vm"]] if "vm" in i else u["vt"]
        vf = p["KF"] / p["TF1"] * (x[i["efd"]] - x[i["xf"]])
        e = self.vref - vm - vf
        y = lead_lag(x[i["xll"]] if "xll" in i else None, e, p["TC"], p["TB"])
        return e, p["KA"] * y

    def rhs(self, x, modes, u):
        p, i = self.p, self.i
        e, ka_y = self.parts(x, u)
        dx = np.zeros(len(x))
        if "vm" in i:
            dx[i["vm"]] = (u["vt"] - x[i["vm"]]) / p["TR"]
        if "xll" in i:
            dx[i["xll"]] = (e - x[i["xll"]]) / p["TB"]
        lo, hi = self.bounds(u)
        vr = held(modes[0], x[i["vr"]], lo, hi)
        dx[i["vr"]] = (ka_y - x[i["vr"]]) / p["TA"] if modes[0] == FREE else 0.0
        efd = x[i["efd"]]
        dx[i["efd"]] = (vr - self.ke * efd - self.sat(efd)) / p["TE"]
        dx[i["xf"]] = (efd - x[i["xf"]]) / p["TF1"]
        return dx

    def out(self, x, modes, u):
        return x[self.i["efd"]]

    def limit(self, j, x, modes, u):
        p = self.p
        _, ka_y = self.parts(x, u)
        lo, hi = self.bounds(u)
        if self.vt_scaled:
            # Held at a moving bound VRMAX·Vt while KA·y ≥ bound + TA·d(bound)/dt.
            rlo = lo + p["TA"] * p["VRMIN"] * u["dvt"]
            rhi = hi + p["TA"] * p["VRMAX"] * u["dvt"]
        else:
            rlo, rhi = lo, hi
        return Limit("lag", x[self.i["vr"]], ka_y, lo, hi, rlo, rhi, self.i["vr"])


class Exst1:
    """EXST1 with KC = 0: VI clamp, lead-lag, KA/(1+sTA), Efd clamp Vt·[VRMIN, VRMAX]."""

    def __init__(self, p, efd0, vt0):
        self.p = p
        y0 = efd0 / p["KA"]
        self.vref = vt0 + y0
        self.names, x0 = [], []
        if p["TR"] > 0:
            self.names.append("vm")
            x0.append(vt0)
        if p["TB"] > 0:
            self.names.append("xll")
            x0.append(y0)
        self.names += ["va", "xf"]
        x0 += [efd0, efd0]
        self.x0 = x0
        self.i = {n: k for k, n in enumerate(self.names)}
        self.n_limits = 2

    def efd(self, x, modes, u):
        p = self.p
        return held(modes[1], x[self.i["va"]], p["VRMIN"] * u["vt"], p["VRMAX"] * u["vt"])

    def err(self, x, modes, u):
        p, i = self.p, self.i
        vm = x[i["vm"]] if "vm" in i else u["vt"]
        vf = p["KF"] / p["TF"] * (self.efd(x, modes, u) - x[i["xf"]])
        return self.vref - vm - vf

    def rhs(self, x, modes, u):
        p, i = self.p, self.i
        vi = held(modes[0], self.err(x, modes, u), p["VIMIN"], p["VIMAX"])
        dx = np.zeros(len(x))
        if "vm" in i:
            dx[i["vm"]] = (u["vt"] - x[i["vm"]]) / p["TR"]
        xll = x[i["xll"]] if "xll" in i else None
        if "xll" in i:
            dx[i["xll"]] = (vi - xll) / p["TB"]
        y = lead_lag(xll, vi, p["TC"], p["TB"])
        dx[i["va"]] = (p["KA"] * y - x[i["va"]]) / p["TA"]
        dx[i["xf"]] = (self.efd(x, modes, u) - x[i["xf"]]) / p["TF"]
        return dx

    def out(self, x, modes, u):
        return self.efd(x, modes, u)

    def limit(self, j, x, modes, u):
        p = self.p
        if j == 0:
            e = self.err(x, modes, u)
            return Limit("clamp", e, e, p["VIMIN"], p["VIMAX"])
        va = x[self.i["va"]]
        return Limit("clamp", va, va, p["VRMIN"] * u["vt"], p["VRMAX"] * u["vt"])


class Esst3a:
    """ESST3A with KI = XL = KC = 0 (VE = KP·Vt, FEX = 1); TA = 0: VR = KA·y clamped, else
    a non-windup lag."""

    def __init__(self, p, efd0, vt0):
        self.p = p
        assert p["KI"] == 0.0 and p["KC"] == 0.0 and p["XL"] == 0.0
        vb0 = min(p["KP"] * vt0, p["VBMAX"])
        vm0 = efd0 / vb0
        vr0 = vm0 / p["KM"] + min(p["KG"] * efd0, p["VGMAX"])
        y0 = vr0 / p["KA"]
        self.vref = vt0 + y0
        # States: sensor, lead-lag, [regulator VR when TA > 0], inner loop VM.
        self.lag_vr = p["TA"] > 0
        self.names = ["vm_s", "xll"] + (["vr"] if self.lag_vr else []) + ["vm"]
        self.x0 = [vt0, y0] + ([vr0] if self.lag_vr else []) + [vm0]
        self.ivm = len(self.x0) - 1
        self.n_limits = 5

    def parts(self, x, modes, u):
        p = self.p
        e = self.vref - x[0]
        vi = held(modes[0], e, p["VIMIN"], p["VIMAX"])
        y = lead_lag(x[1], vi, p["TC"], p["TB"])
        vr_in = x[2] if self.lag_vr else p["KA"] * y
        vr = held(modes[1], vr_in, p["VRMIN"], p["VRMAX"])
        vb_in = p["KP"] * u["vt"]
        vb = held(modes[3], vb_in, -math.inf, p["VBMAX"])
        vm = held(modes[2], x[self.ivm], p["VMMIN"], p["VMMAX"])
        efd = vb * vm
        vg = held(modes[4], p["KG"] * efd, -math.inf, p["VGMAX"])
        return dict(e=e, vi=vi, kay=p["KA"] * y, vr=vr, vb_in=vb_in, efd=efd, vg=vg)

    def rhs(self, x, modes, u):
        p = self.p
        s = self.parts(x, modes, u)
        dx = np.zeros(len(x))
        dx[0] = (u["vt"] - x[0]) / p["TR"]
        dx[1] = (s["vi"] - x[1]) / p["TB"]
        if self.lag_vr:
            dx[2] = (s["kay"] - x[2]) / p["TA"] if modes[1] == FREE else 0.0
        dx[self.ivm] = (
            (p["KM"] * (s["vr"] - s["vg"]) - x[self.ivm]) / p["TM"] if modes[2] == FREE else 0.0
        )
        return dx

    def out(self, x, modes, u):
        return self.parts(x, modes, u)["efd"]

    def limit(self, j, x, modes, u):
        p = self.p
        s = self.parts(x, modes, u)
        if j == 0:
            return Limit("clamp", s["e"], s["e"], p["VIMIN"], p["VIMAX"])
        if j == 1:
            if self.lag_vr:
                return Limit("lag", x[2], s["kay"], p["VRMIN"], p["VRMAX"], state=2)
            return Limit("clamp", s["kay"], s["kay"], p["VRMIN"], p["VRMAX"])
        if j == 2:
            uu = p["KM"] * (s["vr"] - s["vg"])
            return Limit("lag", x[self.ivm], uu, p["VMMIN"], p["VMMAX"], state=self.ivm)
        if j == 3:
            return Limit("clamp", s["vb_in"], s["vb_in"], -math.inf, p["VBMAX"])
        kge = p["KG"] * s["efd"]
        return Limit("clamp", kge, kge, -math.inf, p["VGMAX"])


class Esst1a:
    """ESST1A with VOS = 1, KC = KLR = 0, no UEL/OEL signal: VI clamp, two lead-lags,
    non-windup VA, Efd clamp Vt·[VRMIN, VRMAX], rate feedback from Efd."""

    def __init__(self, p, efd0, vt0):
        self.p = p
        y0 = efd0 / p["KA"]
        self.vref = vt0 + y0
        self.names = ["vm", "xll1", "xll2", "va", "xf"]
        assert p["TR"] > 0 and p["TB"] > 0 and p["TB1"] > 0
        self.x0 = [vt0, y0, y0, efd0, efd0]
        self.n_limits = 3

    def efd(self, x, modes, u):
        p = self.p
        va = held(modes[1], x[3], p["VAMIN"], p["VAMAX"])
        return va, held(modes[2], va, p["VRMIN"] * u["vt"], p["VRMAX"] * u["vt"])

    def sig(self, x, modes, u):
        p = self.p
        va, efd = self.efd(x, modes, u)
        e = self.vref - x[0] - p["KF"] / p["TF"] * (efd - x[4])
        vi = held(modes[0], e, p["VIMIN"], p["VIMAX"])
        y1 = lead_lag(x[1], vi, p["TC"], p["TB"])
        y2 = lead_lag(x[2], y1, p["TC1"], p["TB1"])
        return dict(e=e, vi=vi, y1=y1, kay=p["KA"] * y2, va=va, efd=efd)

    def rhs(self, x, modes, u):
        p = self.p
        s = self.sig(x, modes, u)
        return np.array(
            [
                (u["vt"] - x[0]) / p["TR"],
                (s["vi"] - x[1]) / p["TB"],
                (s["y1"] - x[2]) / p["TB1"],
                (s["kay"] - x[3]) / p["TA"] if modes[1] == FREE else 0.0,
                (s["efd"] - x[4]) / p["TF"],
            ]
        )

    def out(self, x, modes, u):
        return self.sig(x, modes, u)["efd"]

    def limit(self, j, x, modes, u):
        p = self.p
        s = self.sig(x, modes, u)
        if j == 0:
            return Limit("clamp", s["e"], s["e"], p["VIMIN"], p["VIMAX"])
        if j == 1:
            return Limit("lag", x[3], s["kay"], p["VAMIN"], p["VAMAX"], state=3)
        return Limit("clamp", s["va"], s["va"], p["VRMIN"] * u["vt"], p["VRMAX"] * u["vt"])


# ---------------------------------------------------------------------------------------
# Governors.
# ---------------------------------------------------------------------------------------


class Hygov:
    """HYGOV: filter e, PI governor with the desired gate c as the state (velocity clamp
    VELM on dc/dt, non-windup GMIN ≤ c ≤ GMAX), servo g, water column q."""

    def __init__(self, p, pm0, ratio):
        self.p, self.ratio = p, ratio
        q0 = pm0 / ratio / p["At"] + p["qNL"]
        self.nref = p["R"] * q0
        self.names = ["e", "c", "g", "q"]
        self.x0 = [0.0, q0, q0, q0]
        self.n_limits = 2

    def gov(self, x, modes, u):
        p = self.p
        w = u["dw"] / OMEGA0
        c = held(modes[1], x[1], p["GMIN"], p["GMAX"])
        de = (self.nref - w - p["R"] * c - x[0]) / p["Tf"]
        # c = e/r + ∫ e/(r Tr): dc/dt = (de/dt)/r + e/(r Tr).
        dc = de / p["r"] + x[0] / (p["r"] * p["Tr"])
        return w, de, dc, c

    def rhs(self, x, modes, u):
        p = self.p
        _, de, dc, c = self.gov(x, modes, u)
        dcl = held(modes[0], dc, -p["VELM"], p["VELM"])
        return np.array(
            [
                de,
                dcl if modes[1] == FREE else 0.0,
                (c - x[2]) / p["Tg"],
                (1.0 - (x[3] / x[2]) ** 2) / p["TW"],
            ]
        )

    def out(self, x, modes, u):
        p = self.p
        w = u["dw"] / OMEGA0
        h = (x[3] / x[2]) ** 2
        return self.ratio * (p["At"] * h * (x[3] - p["qNL"]) - p["Dturb"] * x[2] * w)

    def limit(self, j, x, modes, u):
        p = self.p
        _, _, dc, _ = self.gov(x, modes, u)
        if j == 0:
            return Limit("clamp", dc, dc, -p["VELM"], p["VELM"])
        dcl = held(modes[0], dc, -p["VELM"], p["VELM"])
        return Limit("lag", x[1], x[1] + dcl, p["GMIN"], p["GMAX"], state=1)


class Gast:
    """GAST: demand, low-value gate with the temperature limit, non-windup valve, turbine
    and exhaust lags."""

    def __init__(self, p, pm0, ratio):
        self.p, self.ratio = p, ratio
        self.pref = pm0 / ratio
        self.names = ["valve", "turbine", "exhaust"]
        self.x0 = [self.pref] * 3
        self.n_limits = 2

    def gate(self, x, u):
        p = self.p
        pd = self.pref - u["dw"] / OMEGA0 / p["R"]
        return pd, p["AT"] + p["KT"] * (p["AT"] - x[2])

    def rhs(self, x, modes, u):
        p = self.p
        pd, lim = self.gate(x, u)
        v = lim if modes[0] == UPPER else pd
        x1 = held(modes[1], x[0], p["VMIN"], p["VMAX"])
        return np.array(
            [
                (v - x[0]) / p["T1"] if modes[1] == FREE else 0.0,
                (x1 - x[1]) / p["T2"],
                (x[1] - x[2]) / p["T3"],
            ]
        )

    def out(self, x, modes, u):
        return self.ratio * (x[1] - self.p["Dturb"] * u["dw"] / OMEGA0)

    def limit(self, j, x, modes, u):
        p = self.p
        pd, lim = self.gate(x, u)
        if j == 0:
            return Limit("clamp", pd, pd, -math.inf, lim)
        v = lim if modes[0] == UPPER else pd
        return Limit("lag", x[0], v, p["VMIN"], p["VMAX"], state=0)


class Ieeeg1:
    """IEEEG1 on the machine base, Pm on the system base = ratio·PHP (single machine)."""

    def __init__(self, p, pm0, ratio):
        self.p, self.ratio = p, ratio
        self.ks = [p["K1"], p["K3"], p["K5"], p["K7"]]
        self.ts = [p["T4"], p["T5"], p["T6"], p["T7"]]
        gv0 = pm0 / ratio / sum(self.ks)
        self.p0 = gv0
        self.names = (["relay"] if p["T1"] > 0 else []) + ["gv"]
        self.x0 = ([0.0] if p["T1"] > 0 else []) + [gv0]
        self.stage = []
        for k, t in enumerate(self.ts):
            if t > 0:
                self.stage.append(len(self.names))
                self.names.append(f"stage{k + 4}")
                self.x0.append(gv0)
            else:
                self.stage.append(None)
        self.igv = self.names.index("gv")
        self.n_limits = 2

    def gate(self, x, modes, u):
        p = self.p
        w = u["dw"] / OMEGA0
        if p["T1"] > 0:
            y1 = p["K"] * lead_lag(x[0], w, p["T2"], p["T1"])
        else:
            y1 = p["K"] * w
        gv = held(modes[1], x[self.igv], p["PMIN"], p["PMAX"])
        return w, (self.p0 - y1 - gv) / p["T3"], gv

    def rhs(self, x, modes, u):
        p = self.p
        w, v, gv = self.gate(x, modes, u)
        dx = np.zeros(len(x))
        if p["T1"] > 0:
            dx[0] = (w - x[0]) / p["T1"]
        vc = held(modes[0], v, p["UC"], p["UO"])
        dx[self.igv] = vc if modes[1] == FREE else 0.0
        y = gv
        for k, s in enumerate(self.stage):
            if s is not None:
                dx[s] = (y - x[s]) / self.ts[k]
                y = x[s]
        return dx

    def out(self, x, modes, u):
        _, _, y = self.gate(x, modes, u)
        php = 0.0
        for k, s in enumerate(self.stage):
            if s is not None:
                y = x[s]
            php += self.ks[k] * y
        return self.ratio * php

    def limit(self, j, x, modes, u):
        p = self.p
        _, v, _ = self.gate(x, modes, u)
        if j == 0:
            return Limit("clamp", v, v, p["UC"], p["UO"])
        vc = held(modes[0], v, p["UC"], p["UO"])
        g = x[self.igv]
        return Limit("lag", g, g + vc, p["PMIN"], p["PMAX"], state=self.igv)


# ---------------------------------------------------------------------------------------
# Stabilizers.
# ---------------------------------------------------------------------------------------


def stab_signal(code, u, ratio):
    return {0: 0.0, 1: u["dw"] / OMEGA0, 3: u["pe"] / ratio, 5: u["vt"]}[code]


class Ieeest:
    """IEEEST. The filter (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + A4 s²)) is
    integrated as its two second-order sections in cascade (two ODEs of order 2),
    not as the Rust model's single canonical form."""

    def __init__(self, p, u0, ratio):
        self.p, self.ratio = p, ratio
        a1, a2, a3, a4, a5, a6 = (p[f"A{k}"] for k in range(1, 7))
        # Both sections proper with A2, A4 > 0 (the cases here): section 1
        # 1/(1 + A1 s + A2 s²): A2 q'' + A1 q' + q = u; section 2 (1 + A5 s + A6 s²)/(1 +
        # A3 s + A4 s²) on q: A4 r'' + A3 r' + r = q, output r + A5 r' + A6 r''.
        assert a2 > 0 and a4 > 0
        self.n_f = 4
        self.names = ["q", "dq", "r", "dr", "x1", "x2", "xw"]
        self.x0 = [u0, 0.0, u0, 0.0, u0, u0, p["KS"] * u0]
        self.n_limits = 2
        lo = -math.inf if p["VCL"] == 0 else p["VCL"]
        hi = math.inf if p["VCU"] == 0 else p["VCU"]
        self.cut = (lo, hi)

    def chain(self, x, u):
        p = self.p
        s = stab_signal(p["ICS"], u, self.ratio)
        q, dq, r, dr = x[0], x[1], x[2], x[3]
        ddq = (s - p["A1"] * dq - q) / p["A2"]
        ddr = (q - p["A3"] * dr - r) / p["A4"]
        f = r + p["A5"] * dr + p["A6"] * ddr
        y1 = lead_lag(x[4], f, p["T1"], p["T2"])
        y2 = lead_lag(x[5], y1, p["T3"], p["T4"])
        v = p["KS"] * y2
        vss = p["T5"] / p["T6"] * (v - x[6])
        return dict(ddq=ddq, ddr=ddr, f=f, y1=y1, v=v, vss=vss)

    def rhs(self, x, modes, u):
        p = self.p
        c = self.chain(x, u)
        return np.array(
            [
                x[1],
                c["ddq"],
                x[3],
                c["ddr"],
                (c["f"] - x[4]) / p["T2"],
                (c["y1"] - x[5]) / p["T4"],
                (c["v"] - x[6]) / p["T6"],
            ]
        )

    def out(self, x, modes, u):
        if modes[1] != FREE:
            return 0.0
        return held(modes[0], self.chain(x, u)["vss"], self.p["LSMIN"], self.p["LSMAX"])

    def limit(self, j, x, modes, u):
        if j == 0:
            v = self.chain(x, u)["vss"]
            return Limit("clamp", v, v, self.p["LSMIN"], self.p["LSMAX"])
        return Limit("clamp", u["vt"], u["vt"], *self.cut)


class Ieeest14:
    """IEEEST of ANDES's IEEE 14 data: no filter, T1 = T2 = T3 = 0 (LL1 bypassed, LL2 a lag
    1/(1 + s T4)), washout KS·sT5/(1 + sT6), clamp, no cut."""

    def __init__(self, p, u0, ratio):
        self.p, self.ratio = p, ratio
        self.names = ["x2", "xw"]
        self.x0 = [u0, p["KS"] * u0]
        self.n_limits = 2

    def vss(self, x, u):
        p = self.p
        s = stab_signal(p["ICS"], u, self.ratio)
        return p["T5"] / p["T6"] * (p["KS"] * x[0] - x[1]), s

    def rhs(self, x, modes, u):
        p = self.p
        _, s = self.vss(x, u)
        return np.array([(s - x[0]) / p["T4"], (p["KS"] * x[0] - x[1]) / p["T6"]])

    def out(self, x, modes, u):
        v, _ = self.vss(x, u)
        return held(modes[0], v, self.p["LSMIN"], self.p["LSMAX"])

    def limit(self, j, x, modes, u):
        if j == 0:
            v, _ = self.vss(x, u)
            return Limit("clamp", v, v, self.p["LSMIN"], self.p["LSMAX"])
        return Limit("clamp", u["vt"], u["vt"], -math.inf, math.inf)


class St2cut:
    """ST2CUT: transducers, washout sT3/(1 + sT4), three lead-lags, clamp, cut relative
    to Vt0. Every lead-lag here has a lag (T6, T8, T10 > 0)."""

    def __init__(self, p, u0s, vt0, ratio):
        self.p, self.ratio = p, ratio
        d0 = [p["K1"] * u0s[0], p["K2"] * u0s[1]]
        self.names, self.x0, self.tr = [], [], []
        for k in range(2):
            if p[f"T{k + 1}"] > 0:
                self.tr.append(len(self.names))
                self.names.append(f"l{k + 1}")
                self.x0.append(d0[k])
            else:
                self.tr.append(None)
        self.names += ["xw", "x5", "x7", "x9"]
        self.x0 += [d0[0] + d0[1], 0.0, 0.0, 0.0]
        self.iw = self.names.index("xw")
        self.n_limits = 2
        lo = -math.inf if p["VCL"] == 0 else p["VCL"] + vt0
        hi = math.inf if p["VCU"] == 0 else p["VCU"] + vt0
        self.cut = (lo, hi)

    def chain(self, x, u):
        p = self.p
        drive = [
            p["K1"] * stab_signal(p["ICS1"], u, self.ratio),
            p["K2"] * stab_signal(p["ICS2"], u, self.ratio),
        ]
        tot = sum(drive[k] if self.tr[k] is None else x[self.tr[k]] for k in range(2))
        y = p["T3"] / p["T4"] * (tot - x[self.iw])
        ins = []
        for k, (ta, tb) in enumerate([("T5", "T6"), ("T7", "T8"), ("T9", "T10")]):
            ins.append(y)
            y = lead_lag(x[self.iw + 1 + k], y, p[ta], p[tb])
        return drive, tot, ins, y

    def rhs(self, x, modes, u):
        p = self.p
        drive, tot, ins, _ = self.chain(x, u)
        dx = np.zeros(len(x))
        for k in range(2):
            if self.tr[k] is not None:
                dx[self.tr[k]] = (drive[k] - x[self.tr[k]]) / p[f"T{k + 1}"]
        dx[self.iw] = (tot - x[self.iw]) / p["T4"]
        for k, tb in enumerate(["T6", "T8", "T10"]):
            dx[self.iw + 1 + k] = (ins[k] - x[self.iw + 1 + k]) / p[tb]
        return dx

    def out(self, x, modes, u):
        if modes[1] != FREE:
            return 0.0
        return held(modes[0], self.chain(x, u)[3], self.p["LSMIN"], self.p["LSMAX"])

    def limit(self, j, x, modes, u):
        if j == 0:
            v = self.chain(x, u)[3]
            return Limit("clamp", v, v, self.p["LSMIN"], self.p["LSMAX"])
        return Limit("clamp", u["vt"], u["vt"], *self.cut)


# ---------------------------------------------------------------------------------------
# The cases (the Rust test builds the same parameters and inputs).
# ---------------------------------------------------------------------------------------


def dc(**kw):
    base = dict(TR=0.0, KA=1.0, TA=1.0, TB=0.0, TC=0.0, VRMAX=1.0, VRMIN=-1.0, KE=1.0,
                TE=1.0, KF=0.0, TF1=1.0, E1=0.0, SE1=0.0, E2=0.0, SE2=0.0)
    base.update(kw)
    return base


def main():
    # EXDC2, Kundur's record: a dip to 0.6 pu (VR held at VRMAX·Vt), then a sine around
    # 1.1 pu (the held VR follows the moving bound, then is released).
    p = dc(TR=0.02, KA=20.0, TA=0.02, TB=1.0, TC=1.0, VRMAX=5.2, VRMIN=-4.16, KE=1.0,
           TE=0.83, KF=0.0754, TF1=1.246)
    m = DcExciter(p, 1.8, 1.03, vt_scaled=True)
    pieces = [(0.0, const(1.03)), (0.1, const(0.6)), (0.6, sine(0.6, 0.95, 0.25, 1.0))]
    write("exdc2_kundur", m, *simulate(m, m.x0, pieces, 3.0, 0.01))

    # IEEEX1, NPCC's record at bus 21 (saturation E1 = 2, SE1 = 0.0016, E2 = 3,
    # SE2 = 1.73): a dip (VR held at VRMAX), then a rise (held at VRMIN), then back.
    p = dc(TR=0.0, KA=50.0, TA=0.06, VRMAX=1.0, VRMIN=-1.0, KE=-0.02, TE=0.5, KF=0.08,
           TF1=1.0, E1=2.0, SE1=0.0016, E2=3.0, SE2=1.73)
    m = DcExciter(p, 2.2, 1.0, vt_scaled=False)
    pieces = [(0.0, const(1.0)), (0.1, const(0.85)), (1.5, const(1.08)), (3.0, const(1.0))]
    write("ieeex1_npcc", m, *simulate(m, m.x0, pieces, 5.0, 0.01))

    # EXST1, IEEE 14's record with tighter limits: VI clamped both ways, Efd clamped at
    # Vt·VRMAX and Vt·VRMIN.
    p = dict(TR=0.02, VIMAX=0.1, VIMIN=-0.1, TC=0.0, TB=0.02, KA=50.0, TA=0.02, VRMAX=4.0,
             VRMIN=-2.0, KC=0.0, KF=0.01, TF=1.0)
    m = Exst1(p, 1.6, 1.02)
    pieces = [(0.0, const(1.02)), (0.1, const(0.8)), (0.5, sine(0.5, 1.1, 0.05, 2.0)),
              (1.5, const(1.0))]
    write("exst1_ieee14", m, *simulate(m, m.x0, pieces, 3.0, 0.005))

    # ESST3A, IEEE 14's record with KI = XL = KC = 0 and VGMAX = 3: VI clamped, VG
    # clamped, then a rise to 1.5 pu: VB clamped at VBMAX, the inner loop VM held at VMMIN = 0.
    p = dict(TR=0.02, VIMAX=0.2, VIMIN=-0.2, KM=8.0, TC=1.0, TB=5.0, KA=20.0, TA=0.0,
             VRMAX=99.0, VRMIN=-99.0, KG=1.0, KP=3.67, KI=0.0, VBMAX=5.48, KC=0.0, XL=0.0,
             VGMAX=3.0, THETAP=3.33, TM=0.4, VMMAX=99.0, VMMIN=0.0)
    m = Esst3a(p, 2.0, 1.03)
    pieces = [(0.0, const(1.03)), (0.1, const(0.7)), (4.0, const(1.5)), (8.0, const(1.03))]
    write("esst3a_ieee14", m, *simulate(m, m.x0, pieces, 12.0, 0.02))

    # The same with a regulator lag TA = 0.05 s and VRMAX = 3, VRMIN = -2: VR held at both.
    p = dict(p, TA=0.05, VRMAX=3.0, VRMIN=-2.0)
    m = Esst3a(p, 2.0, 1.03)
    write("esst3a_lag", m, *simulate(m, m.x0, pieces, 12.0, 0.02))

    # IEEEG1, IEEE 14's record, MBASE/SBASE = 0.6, Pm0 = 0.42 pu (GV0 = 0.7): a speed
    # drop (rate clamped at UO, gate held at PMAX), then a rise (clamped at UC, held at
    # PMIN), then back to synchronous speed.
    p = dict(K=20.0, T1=0.1, T2=0.0, T3=0.2, UO=1.0, UC=-1.0, PMAX=0.95, PMIN=0.0, T4=0.1,
             K1=0.0, K2=0.0, T5=0.0, K3=0.0, K4=0.0, T6=0.0, K5=0.3, K6=0.0, T7=8.72, K7=0.7,
             K8=0.0)
    m = Ieeeg1(p, 0.42, 0.6)
    pieces = [(0.0, const(dw=0.0)), (0.2, const(dw=-0.02 * OMEGA0)),
              (3.0, const(dw=0.05 * OMEGA0)), (5.0, const(dw=0.0))]
    write("ieeeg1_ieee14", m, *simulate(m, m.x0, pieces, 12.0, 0.02))

    # IEEEST, IEEE 14's record (electrical power, MBASE/SBASE = 0.5, Pe0 = 0.4 pu): a power
    # step clamps VSS at LSMIN, then the washout releases it.
    p = dict(ICS=3, A1=0.0, A2=0.0, A3=0.0, A4=0.0, A5=0.0, A6=0.0, T1=0.0, T2=0.0, T3=0.0,
             T4=0.75, T5=1.0, T6=4.2, KS=-2.0, LSMAX=0.1, LSMIN=-0.1, VCU=0.0, VCL=0.0)
    m = Ieeest14(p, 0.4 / 0.5, 0.5)
    pieces = [(0.0, const(pe=0.4)), (0.2, const(pe=0.7)), (6.0, const(pe=0.3))]
    write("ieeest_ieee14", m, *simulate(m, m.x0, pieces, 15.0, 0.02))

    # IEEEST with a fourth-order filter, lead-lags, speed input and the output cut
    # (VCL = 0.9, VCU = 1.1 absolute): a speed sine, clamped, cut off by a voltage rise.
    p = dict(ICS=1, A1=0.05, A2=0.002, A3=0.03, A4=0.001, A5=0.02, A6=0.0005, T1=0.2,
             T2=0.05, T3=0.3, T4=0.1, T5=2.0, T6=2.0, KS=5.0, LSMAX=0.05, LSMIN=-0.05,
             VCU=1.1, VCL=0.9)
    m = Ieeest(p, 0.0, 1.0)
    w = 2.0 * math.pi * 1.2
    dwf = lambda vt: (lambda t: dict(vt=vt, dvt=0.0, dw=0.02 * OMEGA0 * math.sin(w * (t - 0.1)), pe=0.0))
    pieces = [(0.0, const(1.0)), (0.1, dwf(1.0)), (1.5, dwf(1.15)), (2.0, dwf(1.0))]
    write("ieeest_filter_cut", m, *simulate(m, m.x0, pieces, 3.0, 0.005))

    # ST2CUT, IEEE 14's record at bus 2 (speed, K1 = 10) with a power input (K2 = 0.5,
    # T2 = 0.1) and a cut at Vt0 ± 0.1: a speed sine and a power step, clamped, cut off.
    p = dict(ICS1=1, ICS2=3, K1=10.0, K2=0.5, T1=0.0, T2=0.1, T3=3.0, T4=3.0, T5=0.15,
             T6=0.05, T7=0.15, T8=0.05, T9=0.15, T10=0.05, LSMAX=0.05, LSMIN=-0.05,
             VCU=0.1, VCL=-0.1)
    vt0, pe0, ratio = 1.02, 0.6, 0.8
    m = St2cut(p, [0.0, pe0 / ratio], vt0, ratio)
    w = 2.0 * math.pi * 0.8

    def st(vt, pe):
        return lambda t: dict(vt=vt, dvt=0.0, dw=0.002 * OMEGA0 * math.sin(w * (t - 0.1)), pe=pe)

    pieces = [(0.0, const(vt0, pe=pe0)), (0.1, st(vt0, pe0)), (1.0, st(vt0, 0.75)),
              (2.0, st(0.9, 0.75)), (2.5, st(vt0, 0.75))]
    write("st2cut_ieee14", m, *simulate(m, m.x0, pieces, 5.0, 0.01))

    # IEEET1 with typical data and saturation: a dip (VR held at VRMAX), a rise, back.
    p = dc(TR=0.0, KA=400.0, TA=0.04, VRMAX=7.3, VRMIN=-7.3, KE=1.0, TE=0.8, KF=0.03,
           TF1=1.0, E1=2.8, SE1=0.04, E2=3.73, SE2=0.33)
    m = DcExciter(p, 2.5, 1.0, vt_scaled=False)
    pieces = [(0.0, const(1.0)), (0.1, const(0.9)), (1.0, const(1.05)), (2.0, const(1.0))]
    write("ieeet1_typical", m, *simulate(m, m.x0, pieces, 4.0, 0.01))

    # ESDC1A with IEEE 421.5's typical DC1A data, KE = 0 (computed so that VR0 = 0), a
    # sensor and a lead-lag: a dip (VR held at VRMAX), a rise (held at VRMIN).
    p = dc(TR=0.01, KA=46.0, TA=0.06, TB=1.0, TC=0.5, VRMAX=1.0, VRMIN=-0.9, KE=0.0,
           TE=0.46, KF=0.1, TF1=1.0, E1=3.1, SE1=0.33, E2=2.3, SE2=0.1)
    m = DcExciter(p, 2.0, 1.0, vt_scaled=False)
    pieces = [(0.0, const(1.0)), (0.1, const(0.9)), (2.0, const(1.1)), (4.0, const(1.0))]
    write("esdc1a_typical", m, *simulate(m, m.x0, pieces, 6.0, 0.01))

    # ESST1A: VI clamped, VA held at VAMAX and VAMIN, Efd clamped at Vt·VRMAX, Vt·VRMIN.
    p = dict(UEL=1, VOS=1, TR=0.02, VIMAX=0.1, VIMIN=-0.1, TC=0.5, TB=2.0, TC1=0.0,
             TB1=0.1, KA=200.0, TA=0.02, VAMAX=6.0, VAMIN=-5.0, VRMAX=5.0, VRMIN=-4.0,
             KC=0.0, KF=0.02, TF=1.0, KLR=0.0, ILR=0.0)
    m = Esst1a(p, 1.8, 1.0)
    pieces = [(0.0, const(1.0)), (0.1, const(0.85)), (1.5, const(1.1)), (3.0, const(1.0))]
    write("esst1a_typical", m, *simulate(m, m.x0, pieces, 5.0, 0.01))

    # HYGOV (MBASE/SBASE = 0.8, Pm0 = 0.5 pu): speed drops (velocity clamped, gate held at
    # GMAX), a rise (held at GMIN), back to synchronous speed.
    p = dict(R=0.05, r=0.1, Tr=2.0, Tf=0.05, Tg=0.5, VELM=0.2, GMAX=0.9, GMIN=0.2, TW=1.25,
             At=1.2, Dturb=0.5, qNL=0.08)
    m = Hygov(p, 0.5, 0.8)
    pieces = [(0.0, const(dw=0.0)), (0.5, const(dw=-0.01 * OMEGA0)),
              (15.0, const(dw=-0.02 * OMEGA0)), (30.0, const(dw=0.03 * OMEGA0)),
              (40.0, const(dw=0.0))]
    write("hygov_typical", m, *simulate(m, m.x0, pieces, 60.0, 0.05))

    # GAST (MBASE/SBASE = 1, Pm0 = 0.6 pu): a speed drop (valve held at VMAX, then the
    # temperature limit takes the gate and releases it), a rise (held at VMIN), back.
    p = dict(R=0.05, T1=0.4, T2=0.1, T3=3.0, AT=0.9, KT=2.0, VMAX=0.95, VMIN=-0.05,
             Dturb=0.1)
    m = Gast(p, 0.6, 1.0)
    pieces = [(0.0, const(dw=0.0)), (0.5, const(dw=-0.02 * OMEGA0)),
              (15.0, const(dw=0.05 * OMEGA0)), (20.0, const(dw=0.0))]
    write("gast_typical", m, *simulate(m, m.x0, pieces, 35.0, 0.05))


def esst3a_source():
    """VE = |KP e^{jθP} Vt + j(KI + KP e^{jθP} XL) It| with IEEE 14's ESST3A data, for a few
    terminal phasors (complex arithmetic, θP in degrees)."""
    kp = 3.67 * complex(math.cos(math.radians(3.33)), math.sin(math.radians(3.33)))
    ki, xl = 0.435, 0.0098
    path = os.path.join(HERE, "esst3a_source.csv")
    with open(path, "w") as fh:
        fh.write("# ESST3A power source VE (KP = 3.67, THETAP = 3.33 deg, KI = 0.435, XL = 0.0098)\n")
        fh.write("vt_re,vt_im,it_re,it_im,ve\n")
        for vt, it in [(1.03 * complex(math.cos(0.17), math.sin(0.17)), 0.8 * complex(math.cos(-0.26), math.sin(-0.26))),
                       (complex(1.0, 0.0), complex(0.0, 0.0)),
                       (complex(0.2, -0.95), complex(-1.4, 0.3)),
                       (complex(0.5, 0.1), complex(3.0, -2.0))]:
            ve = abs(kp * vt + 1j * (ki + kp * xl) * it)
            fh.write(",".join(repr(v) for v in [vt.real, vt.imag, it.real, it.imag, ve]) + "\n")


if __name__ == "__main__":
    main()
    esst3a_source()
