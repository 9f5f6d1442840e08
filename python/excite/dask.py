"""A sweep's shards on a ``dask.distributed`` cluster.

:func:`sweep` cuts ``excite sweep`` into ``shards`` shards (cell k belongs to shard
k mod n, as ``--shard i/n``), runs each as one Dask task — on the worker, a
:meth:`excite.Study.sweep` of its shard into a scratch folder, returning the folder's
``spec.json`` and cell files as text, so the workers need no shared file system — and
merges them on the client with ``excite sweep --merge``'s code (:func:`excite.merge`):
the result is the table of the unsharded ``excite sweep``, cell for cell. A merge that
lacks a cell fails, naming it.

The workers need ``excite`` installed and the design file (with its data files) at the
path given; relative paths are made absolute on the client.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Sequence

__all__ = ["sweep"]


def _shard(design: str, faults: str, controllers: list[str], index: int, count: int, jobs: int, options: dict[str, Any]) -> dict:
    """One shard, on a worker: ``{"spec.json": text, "cells": {name: text}}``."""
    from . import Study

    with tempfile.TemporaryDirectory(prefix=f"excite-shard-{index}-") as d:
        folder = Path(d) / "sweep"
        Study(design).sweep(faults, controllers, shard=(index, count), out=folder, jobs=jobs, **options)
        cells = {p.name: p.read_text() for p in sorted((folder / "cells").glob("*.json"))}
        return {"spec.json": (folder / "spec.json").read_text(), "cells": cells, "index": index}


def sweep(
    design: str | os.PathLike[str],
    faults: str | Sequence[str],
    controllers: str | Sequence[str],
    client: Any,
    *,
    shards: int | None = None,
    jobs: int = 1,
    out: str | os.PathLike[str] | None = None,
    **options: Any,
):
    """``excite sweep DESIGN --faults FAULTS --controllers CONTROLLERS`` mapped over
    ``client`` (a ``dask.distributed.Client``) in ``shards`` tasks (default: the
    cluster's worker threads), each computing its cells on ``jobs`` threads; returns
    the merged table (a DataFrame with the columns of ``sweep.csv``), written to the
    sweep folder ``out`` if given. ``options`` are :meth:`excite.Study.sweep`'s (the
    search: ``horizon``, ``criterion``, ``limit_deg``, ``criteria``, ``tol``,
    ``d_min``, ``d_max``, ``t_fault``; ``machine_model``; ``--set`` overrides)."""
    from . import InputError, merge

    for bad in ("shard", "force"):
        if bad in options:
            raise InputError(f"{bad}: excite.dask.sweep makes the shards itself")
    if shards is None:
        shards = max(1, sum(client.nthreads().values()))
    if shards < 1:
        raise InputError(f"shards = {shards}: at least one")
    faults_arg = faults if isinstance(faults, str) else ",".join(faults)
    ctrl = [s.strip() for s in controllers.split(",")] if isinstance(controllers, str) else list(controllers)
    design = os.path.abspath(os.fspath(design))
    futures = [
        client.submit(_shard, design, faults_arg, ctrl, i, shards, jobs, options, pure=False)
        for i in range(shards)
    ]
    results = client.gather(futures)
    with tempfile.TemporaryDirectory(prefix="excite-merge-") as d:
        dirs = []
        for r in results:
            folder = Path(d) / f"shard-{r['index']}"
            (folder / "cells").mkdir(parents=True)
            (folder / "spec.json").write_text(r["spec.json"])
            for name, text in r["cells"].items():
                (folder / "cells" / name).write_text(text)
            dirs.append(folder)
        target = Path(out) if out is not None else Path(d) / "merged"
        return merge(dirs, target)
