"""Study.run against `excite run`: the same trajectory to the last digit written, the
same summary, the same files; overrides and errors as the command line has them."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import excite


def read_csv(path):
    # Every number of trajectory.csv is the shortest text that parses back to the
    # identical float (Ryū); pandas' parser (round-trip exact since pandas 3) reads
    # exactly that float, which the bitwise comparisons below check.
    return pd.read_csv(path)


@pytest.mark.parametrize("controller", ["avr", "lqr"])
def test_trajectory_equals_cli_csv(paper, cli, tmp_path, controller):
    out = tmp_path / "cli"
    cli("run", "designs/paper.toml", "--case", "case3", "--controller", controller, "--out", str(out), "--no-rrd")
    cli_df = read_csv(out / "trajectory.csv")
    run = paper.run(case="case3", controller=controller)
    df = run.trajectory
    assert list(df.columns) == list(cli_df.columns)
    assert len(df) == len(cli_df) > 2000  # 20 s at 10 ms, plus the event rows
    # Bit for bit: the file's digits are the shortest round-trip form of these floats.
    for c in df.columns:
        a, b = df[c].to_numpy(), cli_df[c].to_numpy()
        assert np.array_equal(a, b), f"{c}: max |Δ| = {np.max(np.abs(a - b))}"
    # The numpy form is the same data.
    arrays = run.arrays()
    assert list(arrays) == list(df.columns)
    assert np.array_equal(arrays["G3.delta"], cli_df["G3.delta"].to_numpy())
    # summary.json: the same record, apart from the timings of the process.
    cli_summary = json.loads((out / "summary.json").read_text())
    ours = dict(run.summary)
    for s in (cli_summary, ours):
        s.pop("wall_s")
    assert ours == cli_summary


def test_write_gives_the_cli_files(paper, cli, tmp_path):
    cli("run", "designs/paper.toml", "--case", "case3", "--out", str(tmp_path / "cli"), "--no-rrd")
    paper.run(case="case3").write(tmp_path / "py")
    assert (tmp_path / "py" / "trajectory.csv").read_bytes() == (tmp_path / "cli" / "trajectory.csv").read_bytes()


def test_overrides_are_set_keys(paper, cli, tmp_path):
    # `--t-end 3 --set simulation.output_dt=0.005` on the command line.
    out = tmp_path / "cli"
    cli("--set", "simulation.output_dt=0.005", "run", "designs/paper.toml", "--case", "case1", "--t-end", "12", "--out", str(out), "--no-rrd")
    run = paper.run(case="case1", t_end=12.0, **{"simulation.output_dt": 0.005})
    cli_df = read_csv(out / "trajectory.csv")
    assert len(run) == len(cli_df)
    assert np.array_equal(run.trajectory["G3.efd"].to_numpy(), cli_df["G3.efd"].to_numpy())
    # The `__` spelling is the same override.
    again = paper.run(case="case1", t_end=12.0, simulation__output_dt=0.005)
    assert np.array_equal(again.arrays()["G3.efd"], run.arrays()["G3.efd"])
    # 12 s at 5 ms: 2401 grid rows, and a second row (the right limit) at each of the
    # two network events, which fall on the grid (10 s, 10.12 s).
    assert len(run) == 2401 + 2


@pytest.mark.parametrize(
    "flags, kwargs",
    [
        (["--machine-model", "classical"], {"machine_model": "classical"}),
        (["--set", "network.formulation=algebraic", "--set", "loads.kp=1"], {"network__formulation": "algebraic", "loads__kp": 1}),
    ],
)
def test_model_choices_equal_the_cli(paper, cli, tmp_path, flags, kwargs):
    out = tmp_path / "cli"
    cli("run", "designs/paper.toml", "--case", "case1", "--t-end", "12", *flags, "--out", str(out), "--no-rrd")
    run = paper.run(case="case1", t_end=12.0, **kwargs)
    cli_df = read_csv(out / "trajectory.csv")
    assert list(run.trajectory.columns) == list(cli_df.columns)
    assert np.array_equal(run.trajectory.to_numpy(), cli_df.to_numpy())
    # It is another model: not the default run.
    default = paper.run(case="case1", t_end=12.0).arrays()["G3.delta"]
    assert np.max(np.abs(default - run.arrays()["G3.delta"])) > 1e-6


def test_quick_scenario_flags(paper, cli, tmp_path):
    out = tmp_path / "cli"
    cli("run", "designs/paper.toml", "--fault", "bus:16", "--t-fault", "1", "--t-clear", "1.1", "--t-end", "3", "--out", str(out), "--no-rrd")
    run = paper.run(fault="bus:16", t_fault=1.0, t_clear=1.1, t_end=3.0)
    cli_df = read_csv(out / "trajectory.csv")
    assert np.array_equal(run.trajectory.to_numpy(), cli_df.to_numpy())


def test_bad_input_is_a_value_error_with_the_cli_message(paper, repo):
    with pytest.raises(excite.InputError, match="case9") as e:
        paper.run(case="case9")
    assert isinstance(e.value, ValueError)
    with pytest.raises(excite.InputError, match="mpc.nonsense|nonsense"):
        paper.run(case="case3", mpc__nonsense=1.0)
    with pytest.raises(ValueError, match="--set `simulation.output_dt"):
        paper.run(case="case3", **{"simulation.output_dt": float("nan")})
    with pytest.raises(excite.InputError, match="unknown machine model `fifth-order`"):
        paper.run(case="case3", machine_model="fifth-order")
    with pytest.raises(excite.InputError, match="controller `nope`"):
        paper.run(case="case3", controller="nope")
    with pytest.raises(excite.InputError, match="no-such.toml"):
        excite.Study(repo / "designs" / "no-such.toml")
    # Errors are the workbench's classes.
    assert issubclass(excite.ExciteError, RuntimeError)
    assert not issubclass(excite.InputError, RuntimeError)


def test_record_holds_what_the_cli_recording_holds(paper, cli, tmp_path):
    """Run.record writes the recording `excite run` streams: the same entities, row
    counts and components (`excite view --list`, read back by the viewer crate)."""
    cli("run", "designs/paper.toml", "--case", "case3", "--out", str(tmp_path / "cli"))
    path = tmp_path / "py" / "run.rrd"
    paper.run(case="case3", controller="avr").record(path)
    ours = cli("view", "--list", str(path))
    theirs = cli("view", "--list", str(tmp_path / "cli" / "recording.rrd"))
    assert ours == theirs
    assert "/case3/avr/G3/delta  2003 rows" in ours


@pytest.mark.parametrize(
    "flags, call",
    [
        (["--set", "mpc.nonsense=1"], lambda s: s.run(case="case3", mpc__nonsense=1)),
        (["--case", "case9"], lambda s: s.run(case="case9")),
        (["--case", "case3", "--t-end", "-1"], lambda s: s.run(case="case3", t_end=-1.0)),
    ],
)
def test_errors_carry_the_cli_message(paper, cli_error, flags, call):
    """Bad input: the CLI exits 2 with a message; Python raises InputError with it."""
    code, stderr = cli_error("run", "designs/paper.toml", *flags, "--no-rrd", "--out", "/tmp/excite-never-written")
    assert code == 2
    with pytest.raises(excite.InputError) as e:
        call(paper)
    # The CLI prints `error: <message>` (the design path as given on each side).
    message = str(e.value).replace(paper.path, "designs/paper.toml")
    assert message in stderr, (message, stderr)


def test_the_gil_is_released_while_rust_runs(paper):
    """While a CCT search runs in one thread, Python code runs in another. Were the GIL
    held by the search, this thread could run no bytecode from the switch interval
    (5 ms) after the search entered Rust until it returned: its loop would show one
    gap as long as the search. With the GIL released it runs all along, its longest
    gap set by the OS scheduler (milliseconds), far below half of the search."""
    import threading
    import time

    done = threading.Event()
    span = {}

    def search():
        span["start"] = time.perf_counter()
        span["cct"] = paper.cct(
            "bus:16",
            ["avr", "pss", "lqr", "mpc", "cmpc"],
            horizon=10.0,
            criteria="angle",
            tol=1e-6,
        )
        span["end"] = time.perf_counter()
        done.set()

    stamps = []
    worker = threading.Thread(target=search)
    worker.start()
    while not done.is_set():
        now = time.perf_counter()
        if not stamps or now - stamps[-1] > 1e-4:
            stamps.append(now)
    worker.join()
    assert len(span["cct"]) == 5
    t0, t1 = span["start"], span["end"]
    assert t1 - t0 > 0.2, "the search is too short to tell"
    inside = [t for t in stamps if t0 <= t <= t1]
    gaps = [b - a for a, b in zip([t0, *inside], [*inside, t1])]
    assert max(gaps) < 0.5 * (t1 - t0), (max(gaps), t1 - t0)
