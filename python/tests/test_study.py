"""The study's own data against the command line: cases, gains (`excite gains --json`),
modes (`excite modes --json`), comparisons (`excite compare --json`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import excite


def test_cases_and_variants(paper):
    assert paper.name == "paper"
    assert paper.cases() == ["case1", "case2", "case3"]
    v = paper.variants()
    assert "avr" in v and any(x.startswith("lqr") for x in v) and any(x.startswith("cmpc") for x in v)


def test_gains_equal_cli_json(paper, cli):
    ref = json.loads(cli("gains", "designs/paper.toml", "--json"))
    g = paper.gains()
    for sec in ("mpc", "lqr"):
        for key, value in ref[sec].items():
            ours = g[sec][key]
            if key == "poles":
                p = np.asarray(value)
                assert np.array_equal(ours, p[:, 0] + 1j * p[:, 1])
            else:
                assert np.array_equal(np.asarray(ours), np.asarray(value)), key
    # The closed loop of K_mpc on the augmented model is stable (every pole in the
    # left half plane), as `excite gains` reports.
    assert np.all(g["mpc"]["poles"].real < 0)
    assert g["lqr"]["k"].ndim == 2


def test_gains_follow_overrides(paper):
    a = paper.gains()["mpc"]["k"]
    b = paper.gains(mpc__p=[2.0])["mpc"]["k"]
    assert a.shape == b.shape and not np.allclose(a, b)


@pytest.mark.parametrize("controller", ["avr", "lqr"])
def test_modes_equal_cli_json(paper, cli, controller):
    ref = json.loads(cli("modes", "designs/paper.toml", "--controller", controller, "--json"))
    assert paper.modes(controller) == ref
    assert len(ref["modes"]) == 12


def test_compare_equals_cli_json(paper, cli):
    args = ["--cases", "case3", "--controllers", "avr,lqr", "--lie", "paper"]
    ref = json.loads(cli("compare", "designs/paper.toml", *args, "--json", "--no-rrd"))
    ours = paper.compare("case3", ["avr", "lqr"], lie="paper")
    for doc in (ref, ours):
        for r in doc["runs"]:
            r.pop("wall_s")
    assert ours == ref
    assert [r["label"] for r in ours["runs"]] == ["avr", "lqr-paper"]


def test_without_pandas(repo):
    """numpy alone: Run.arrays() works, Run.trajectory says what is missing."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['pandas'] = None\n"
        "import excite\n"
        "r = excite.Study('designs/paper.toml').run(case='case3')\n"
        "a = r.arrays(); assert len(a['t']) == len(r) == 2003\n"
        "try:\n"
        "    r.trajectory\n"
        "except ImportError as e:\n"
        "    print('ImportError:', e)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "Run.trajectory needs pandas; Run.arrays() gives numpy arrays" in p.stdout
