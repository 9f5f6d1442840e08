"""A controller written in Python, run as a sampled law through Study.run.

References: the design file's own `vref_step` disturbance (Vc enters the exciter as
KA·(Vref + Vc − Vt), so a held Vc step equals a Vref step of the same size, made by the
engine without any controller), the trajectory's own rows (the measurements a step
sees), and the count of control instants t0 + k·Δt."""

from __future__ import annotations

import numpy as np
import pytest

import excite

DV = 0.02  # pu
T_STEP = 1.0  # s, a multiple of the control period


@pytest.fixture(scope="module")
def vstep_design(tmp_path_factory, repo):
    d = tmp_path_factory.mktemp("design")
    path = d / "vstep.toml"
    path.write_text(
        f'extends = "{repo / "designs" / "paper.toml"}"\n'
        "[[case]]\n"
        'name = "vstep"\n'
        'description = "Vref of G3 raised by 0.02 pu at 1 s"\n'
        "[[case.disturbance]]\n"
        'kind = "vref_step"\n'
        'machine = "G3"\n'
        f"dv = {DV}\n"
        f"t_on = {T_STEP}\n"
        "[[case]]\n"
        'name = "rest"\n'
        'description = "no disturbance"\n'
    )
    return path


class Step:
    """Vc = DV on G3 from T_STEP on (a dict keyed by machine name)."""

    name = "vcstep"

    def __init__(self):
        self.calls = []

    def step(self, t, measurements):
        self.calls.append((t, measurements))
        return {"G3": DV if t >= T_STEP - 1e-9 else 0.0}


def test_held_vc_step_equals_a_vref_step(vstep_design):
    # Tight tolerances: the two runs restart the integrator at other instants (the
    # controller's every 10 ms), so they differ by integration error alone.
    study = excite.Study(vstep_design, simulation__rtol=1e-10, simulation__atol=1e-12)
    ref = study.run(case="vstep", controller="avr", t_end=4.0)
    # The same system without the disturbance, the step made by the Python law.
    ctrl = Step()
    run = study.run(case="rest", t_end=4.0, controller=ctrl, sample_dt=0.01)
    assert run.label == "vcstep"
    a, b = ref.arrays(), run.arrays()
    # The rows differ by the event rows of the Vref step (two rows at 1 s).
    ta, tb = a["t"], b["t"]
    keep = np.r_[True, np.diff(ta) > 0]
    keep_b = np.r_[True, np.diff(tb) > 0]
    assert np.array_equal(ta[keep], tb[keep_b])
    assert abs(a["G3.vt"][keep][-1] - a["G3.vt"][0]) > 1e-3  # the step moves the voltage
    for sig in ("G3.vt", "G3.efd", "G3.delta", "G4.vt", "G1.delta"):
        x, y = a[sig][keep], b[sig][keep_b]
        assert np.max(np.abs(x - y)) < 1e-7 * max(1.0, np.max(np.abs(x))), sig
    # Vc is held from the instant at 1 s: zero before, DV from then on.
    vc = b["G3.vc"][keep_b]
    assert np.all(vc[tb[keep_b] < T_STEP - 1e-9] == 0.0)
    assert np.all(vc[tb[keep_b] > T_STEP + 1e-9] == DV)
    assert np.all(b["G4.vc"] == 0.0)
    # One call per control instant 0, 0.01, …, 3.99 (none at the end of the run: no
    # interval follows it).
    assert len(ctrl.calls) == 400
    assert np.allclose([t for t, _ in ctrl.calls], np.arange(400) * 0.01, atol=1e-12)


def test_measurements_are_the_plant_at_the_instant(paper):
    ctrl = Step()
    run = paper.run(case="case3", controller=ctrl, sample_dt=0.05, t_end=12.0)
    arr = run.arrays()
    t = arr["t"]
    assert set(ctrl.calls[0][1]) == {"G3", "G4"}
    assert set(ctrl.calls[0][1]["G3"]) == {"delta", "omega", "dw", "e_q_prime", "e_d_prime", "efd", "i_d", "i_q", "p_e", "q_e", "v_t"}
    checked = 0
    for ti, m in ctrl.calls:
        rows = np.flatnonzero(np.abs(t - ti) < 1e-9)
        if len(rows) != 1:  # an event instant has two rows (left and right limits)
            continue
        k = rows[0]
        for name in ("G3", "G4"):
            assert m[name]["dw"] == pytest.approx(arr[f"{name}.dw"][k], rel=1e-12, abs=1e-15)
            assert m[name]["v_t"] == pytest.approx(arr[f"{name}.vt"][k], rel=1e-12)
            assert m[name]["efd"] == pytest.approx(arr[f"{name}.efd"][k], rel=1e-12)
            assert m[name]["p_e"] == pytest.approx(arr[f"{name}.pe"][k], rel=1e-12)
            assert m[name]["omega"] - m[name]["dw"] == pytest.approx(2 * np.pi * 60, rel=1e-12)
        checked += 1
    assert checked > 200


class SpeedFeedback:
    """A proportional speed stabilizer, Vc = −K·Δω/ω0 clipped to ±0.1 pu, as a list in
    the order of the controlled machines."""

    def __init__(self, machines, k=20.0):
        self.machines = machines
        self.k = k
        self.calls = 0
        self.returned = []

    def step(self, t, measurements):
        self.calls += 1
        w0 = 2 * np.pi * 60
        vc = [float(np.clip(-self.k * measurements[m]["dw"] / w0, -0.1, 0.1)) for m in self.machines]
        self.returned.append((t, vc))
        return vc


def test_python_controller_runs_case3_through_the_sampled_law(paper):
    machines = paper.controlled_machines()
    assert machines == ["G3", "G4"]
    ctrl = SpeedFeedback(machines)
    run = paper.run(case="case3", controller=ctrl)
    s = run.summary
    assert run.failure is None
    assert s["status"]["kind"] == "completed"
    # The sampled law's instants: 0, 10 ms, …, 19.99 s ([cmpc] sample_dt = 0.01).
    assert ctrl.calls == 2000
    d = s["controller_diagnostics"]
    assert d["python_calls"] == 2000 and d["sample_dt"] == 0.01
    # The row of each instant (a single row: not an event's) shows the Vc returned
    # there, exactly: the held value applies from its instant on.
    arr = run.arrays()
    t = arr["t"]
    checked = 0
    for tk, vc in ctrl.returned:
        rows = np.flatnonzero(np.abs(t - tk) < 1e-9)
        if len(rows) == 1:
            assert arr["G3.vc"][rows[0]] == vc[0] and arr["G4.vc"][rows[0]] == vc[1]
            checked += 1
    assert checked >= 1990
    assert np.max(np.abs(arr["G3.vc"])) > 1e-4
    # It changes the run: not the AVR's trajectory.
    avr = paper.run(case="case3").arrays()
    assert np.max(np.abs(avr["G3.delta"] - arr["G3.delta"])) > 1e-4


def test_controller_errors(paper):
    class Raises:
        def step(self, t, m):
            if t > 10.0:
                raise ZeroDivisionError("boom")
            return [0.0, 0.0]

    with pytest.raises(ZeroDivisionError, match="boom"):
        paper.run(case="case3", controller=Raises())

    class Short:
        def step(self, t, m):
            return [0.0]

    with pytest.raises(excite.InputError, match="returned 1 values of Vc; expected 2"):
        paper.run(case="case3", controller=Short())

    class Unknown:
        def step(self, t, m):
            return {"G7": 0.1}

    with pytest.raises(excite.InputError, match="`G7`, which is not a controlled machine"):
        paper.run(case="case3", controller=Unknown())

    class Nan:
        def step(self, t, m):
            return [float("nan"), 0.0]

    with pytest.raises(excite.InputError, match="Vc of G3 = NaN"):
        paper.run(case="case3", controller=Nan())

    with pytest.raises(excite.InputError, match="sample_dt"):
        paper.run(case="case3", controller=Short(), sample_dt=0.0)
    with pytest.raises(excite.InputError, match="step"):
        paper.run(case="case3", controller=object())
