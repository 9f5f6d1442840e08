"""Study.cct and Study.sweep against `excite cct --json` and `excite sweep`, cell for
cell, and excite.dask.sweep on a real LocalCluster against the same CLI sweep."""

from __future__ import annotations

import json
import os

import pandas as pd
import pytest

import excite

# A short search keeps the suite quick: 2-s horizon after the onset, 2 ms bracket.
SEARCH = dict(horizon=2.0, tol=2e-3)
SEARCH_FLAGS = ["--horizon", "2", "--tol", "0.002"]
FAULTS = ["bus:16", "line:16-19@0.5", "bus:32"]
CONTROLLERS = ["avr", "lqr"]


def test_cct_equals_cli_json(paper, cli):
    ours = paper.cct("bus:16", ["avr", "lqr"], criteria="angle", **SEARCH)
    theirs = json.loads(cli("cct", "designs/paper.toml", "--fault", "bus:16", "--controller", "avr,lqr", "--criteria", "angle", *SEARCH_FLAGS, "--json"))
    assert ours == theirs
    assert [r["controller"] for r in ours] == ["avr", "lqr-paper"]
    assert all(r["outcome"] == "found" for r in ours)
    # The bracket is the tolerance wide and holds the CCT at its midpoint.
    for r in ours:
        assert r["unstable_s"] - r["stable_s"] <= 2e-3 + 1e-12
        assert r["cct_s"] == pytest.approx((r["stable_s"] + r["unstable_s"]) / 2, abs=1e-15)


@pytest.fixture(scope="module")
def cli_sweep(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "sweep"
    cli("sweep", "designs/paper.toml", "--faults", ",".join(FAULTS), "--controllers", ",".join(CONTROLLERS), *SEARCH_FLAGS, "--out", str(out))
    return out


def test_sweep_equals_cli_sweep(paper, cli_sweep, tmp_path):
    out = tmp_path / "py"
    df = paper.sweep(FAULTS, CONTROLLERS, out=out, **SEARCH)
    assert (out / "sweep.csv").read_bytes() == (cli_sweep / "sweep.csv").read_bytes()
    ref = excite.read_sweep(cli_sweep / "sweep.csv")
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert list(df.columns) == [
        "index", "fault", "controller", "outcome", "cct_s", "stable_s", "unstable_s",
        "runs", "criterion", "limit_deg", "horizon_s", "reason",
    ]
    assert len(df) == len(FAULTS) * len(CONTROLLERS)
    assert df["cct_s"].notna().sum() >= 4
    # Without a folder: the same table, from a scratch folder.
    pd.testing.assert_frame_equal(paper.sweep(FAULTS, CONTROLLERS, **SEARCH), ref, check_exact=True)


def test_sharded_sweep_merges_to_the_cli_sweep(paper, cli_sweep, tmp_path):
    dirs = []
    for i in range(2):
        d = tmp_path / f"shard-{i}"
        part = paper.sweep(FAULTS, CONTROLLERS, shard=(i, 2), out=d, **SEARCH)
        assert sorted(part["index"]) == [k for k in range(6) if k % 2 == i]
        dirs.append(d)
    merged = excite.merge(dirs, tmp_path / "all")
    pd.testing.assert_frame_equal(merged, excite.read_sweep(cli_sweep / "sweep.csv"), check_exact=True)
    with pytest.raises(excite.InputError, match="missing"):
        excite.merge(dirs[:1], tmp_path / "half")


def test_dask_local_cluster_sweep_equals_cli_sweep(repo, cli_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    import excite.dask

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            df = excite.dask.sweep(repo / "designs" / "paper.toml", FAULTS, CONTROLLERS, client, shards=3, out=tmp_path / "dask", **SEARCH)
            # A real cluster: two worker processes besides this one, each with excite.
            pids = client.run(os.getpid)
            assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
            assert set(client.run(lambda: __import__("excite").__name__).values()) == {"excite"}
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == (cli_sweep / "sweep.csv").read_bytes()
    pd.testing.assert_frame_equal(df, excite.read_sweep(cli_sweep / "sweep.csv"), check_exact=True)


def test_search_errors(paper):
    with pytest.raises(excite.InputError, match="pairwise or coi"):
        paper.cct("bus:16", criterion="nope")
    with pytest.raises(excite.InputError, match="fault"):
        paper.cct("bus:", ["avr"])
    with pytest.raises(excite.InputError, match="shard"):
        paper.sweep(["bus:16"], ["avr"], shard=(2, 2))
