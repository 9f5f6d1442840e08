"""excite from Python: the workbench of the ``excite`` command line, as a package.

The classes mirror the workbench crate (``excite-study``), not the command line:

- :class:`Study` — a design file at its operating point (``Study("designs/paper.toml")``),
  with its cases, variants and gains, and the batch entry points: :meth:`Study.run`,
  :meth:`Study.compare`, :meth:`Study.cct`, :meth:`Study.sweep`, :meth:`Study.modes`;
- :class:`Run` — one finished run: :attr:`Run.trajectory` (a pandas DataFrame with the
  columns of ``trajectory.csv``), :meth:`Run.arrays` (numpy arrays, without pandas),
  :attr:`Run.summary` (the dict of ``summary.json``), :meth:`Run.write` (the files of
  ``excite run``) and :meth:`Run.record` (the Rerun recording);
- :mod:`excite.dask` — a sweep's shards mapped over a ``dask.distributed`` client.

Keyword arguments are named like the command line's flags (``--t-fault`` → ``t_fault``,
``--machine-model`` → ``machine_model``, ``--limit-deg`` → ``limit_deg``), so
``excite COMMAND --help`` documents both. Every other keyword argument is a ``--set``
override of the design file, its dots written as ``__`` or passed in a dict:
``study.run(case="case3", mpc__p=1.5)`` or ``study.run(case="case3",
**{"simulation.output_dt": 0.005})``.

Errors are exceptions with the command line's messages: bad input is
:class:`InputError` (a ``ValueError``), any other failure :class:`ExciteError` (a
``RuntimeError``). The GIL is released while Rust runs; batches (``compare``, ``sweep``)
run on all cores inside Rust.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from typing import Any, Mapping, Sequence

import numpy as np

from . import _native
from ._native import ExciteError, InputError

__all__ = [
    "SEARCH_DEFAULTS",
    "ExciteError",
    "InputError",
    "Run",
    "Study",
    "read_sweep",
    "merge",
]

# The options of a CCT search and their defaults (`excite cct` / `excite sweep`'s
# SearchArgs): `horizon` [s after the onset], `criterion` (pairwise | coi), `limit_deg`
# [°], `criteria` (of angle, frequency, voltage, settling; None: the design's), `tol`
# [s], `d_min`, `d_max` [s], `t_fault` [s].
SEARCH_DEFAULTS: dict[str, Any] = {
    "horizon": 5.0,
    "criterion": "pairwise",
    "limit_deg": 180.0,
    "criteria": None,
    "tol": 1e-3,
    "d_min": 0.01,
    "d_max": 1.0,
    "t_fault": 1.0,
}


def _search(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The search options of keyword arguments (defaults filled in), and the rest
    (``--set`` overrides)."""
    search = {k: options.get(k, v) for k, v in SEARCH_DEFAULTS.items()}
    if search["criteria"] is not None:
        search["criteria"] = ",".join(_names(search["criteria"]))
    for k in ("horizon", "limit_deg", "tol", "d_min", "d_max", "t_fault"):
        search[k] = float(search[k])
    return search, {k: v for k, v in options.items() if k not in SEARCH_DEFAULTS}


def _toml(value: Any, key: str) -> str:
    """A Python value as the TOML text of a ``--set`` value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            raise InputError(f"--set `{key}={x}`: the value must be a finite number")
        return repr(x)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v, key) for v in value) + "]"
    raise InputError(
        f"--set `{key}`: a value of type {type(value).__name__} is not a setting "
        "(a number, a bool, a string or a list of them)"
    )


def _settings(overrides: Mapping[str, Any]) -> list[str]:
    """``--set`` arguments (``section.key=value``) of keyword overrides."""
    return [f"{k.replace('__', '.')}={_toml(v, k.replace('__', '.'))}" for k, v in overrides.items()]


def _names(x: str | Sequence[str] | None) -> list[str]:
    """A comma-separated list or a sequence of names, as a list."""
    if x is None:
        return []
    if isinstance(x, str):
        return [s.strip() for s in x.split(",") if s.strip()]
    return [str(s) for s in x]


def read_sweep(path: str | os.PathLike[str]):
    """A ``sweep.csv`` as a pandas DataFrame (every number parsed back to the identical
    float, empty cells as NaN)."""
    import pandas as pd

    # pandas 3's default parser is round-trip exact; before it, only "round_trip" was.
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    return pd.read_csv(path, **exact)


def merge(dirs: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str], partial: bool = False):
    """Merge sweep folders (shards of one sweep) into ``out`` (``excite sweep --merge``);
    returns the merged table (:func:`read_sweep`)."""
    path = _native.merge([os.fspath(d) for d in dirs], os.fspath(out), partial)
    return read_sweep(path)


class Run:
    """One finished run (what ``excite run`` writes, in memory)."""

    def __init__(self, native: _native.Run, study: "_native.Study") -> None:
        self._native = native
        self._study = study
        self._summary: dict | None = None

    @property
    def case(self) -> str:
        """The case's name."""
        return self._native.case

    @property
    def label(self) -> str:
        """The controller's label (names the run folder, the table row, the entity path)."""
        return self._native.label

    def __len__(self) -> int:
        return len(self._native)

    def __repr__(self) -> str:
        return f"<excite.Run {self.case}/{self.label}: {self._native.one_line()}>"

    def columns(self) -> list[str]:
        """The column names of ``trajectory.csv``: ``t``, then per machine
        ``G<k>.delta`` (rad), ``.omega``, ``.dw`` (rad/s), ``.vt``, ``.efd``, ``.vc``,
        ``.pe``, ``.qe`` (pu), then ``line.<A>-<B>.p_mw`` (MW)."""
        return self._native.columns()

    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory as numpy arrays (float64, one per column of
        ``trajectory.csv``, in its order), read-only views of one buffer."""
        cols = self._native.columns()
        data = np.frombuffer(self._native.data(), dtype="<f8").reshape(len(cols), len(self))
        return {c: data[i] for i, c in enumerate(cols)}

    def coi(self) -> np.ndarray:
        """The centre-of-inertia angle δ_COI = Σ Hᵢ δᵢ / Σ Hᵢ [rad] at every row (the
        report's angle figures show δ − δ_COI)."""
        return np.asarray(self._native.coi(), dtype=float)

    @property
    def trajectory(self):
        """The trajectory as a pandas DataFrame with the columns of ``trajectory.csv``
        (the same float64 values the file writes in their shortest round-trip form)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - exercised without pandas only
            raise ImportError("Run.trajectory needs pandas; Run.arrays() gives numpy arrays") from e
        return pd.DataFrame(self.arrays(), copy=True)

    @property
    def summary(self) -> dict:
        """The dict of ``summary.json``."""
        if self._summary is None:
            self._summary = json.loads(self._native.summary_json())
        return self._summary

    @property
    def failure(self) -> tuple[float, str] | None:
        """``(t, reason)`` if the integration failed (``excite run`` then exits 1),
        else None. A loss of synchronism is not a failure: see ``summary["stable"]``."""
        return self._native.failure()

    def write(self, folder: str | os.PathLike[str]) -> None:
        """Write ``folder/trajectory.csv`` and ``folder/summary.json``, the files of
        ``excite run`` (each written beside its target and renamed over it)."""
        self._native.write(os.fspath(folder))

    def record(self, path: str | os.PathLike[str]) -> None:
        """Write the run's Rerun recording (``.rrd``: the viewer's layout, the design
        panel, and a sampled MPC's QP records) to ``path``; ``excite view PATH`` opens
        it."""
        self._native.record(self._study, os.fspath(path))


class Study:
    """A design file at its operating point (``excite_study::Study``).

    ``Study(path, machine_model=None, **overrides)``: ``overrides`` are ``--set``
    settings of the design file (``mpc__p=1.5``, ``**{"simulation.rtol": 1e-8}``); every
    method accepts more of them, and ``machine_model`` (``classical``, ``one-axis``,
    ``two-axis``), for that call alone.
    """

    def __init__(self, path: str | os.PathLike[str], *, machine_model: str | None = None, **overrides: Any) -> None:
        self.path = os.fspath(path)
        self._settings = _settings(overrides)
        self._machine_model = machine_model
        self._native = _native.Study(self.path, self._settings, machine_model)

    def _with(self, overrides: Mapping[str, Any], machine_model: str | None = None) -> "_native.Study":
        """The native study of one call: this one, or the design loaded again with more
        overrides or another machine model."""
        if not overrides and machine_model in (None, self._machine_model):
            return self._native
        return _native.Study(
            self.path,
            self._settings + _settings(overrides),
            machine_model if machine_model is not None else self._machine_model,
        )

    def __repr__(self) -> str:
        return f"<excite.Study {self.name!r} ({self.path})>"

    @property
    def name(self) -> str:
        """The design's name."""
        return self._native.name

    def cases(self) -> list[str]:
        """The names of the design's ``[[case]]`` entries."""
        return self._native.cases()

    def variants(self) -> list[str]:
        """The labels of the design's controller variants (those of ``excite report``)."""
        return self._native.variants()

    def controlled_machines(self) -> list[str]:
        """The machines a controller acts on (``[control] machines``)."""
        return self._native.controlled_machines()

    def gains(self, **overrides: Any) -> dict[str, dict[str, Any]]:
        """The gain design (``excite gains --json``) with numpy arrays: ``{"mpc": {"p",
        "n", "tp", "l0", "omega", "psi", "k", "poles"}, "lqr": {"k", "poles"}}``, poles
        as complex arrays."""
        g = json.loads(self._with(overrides).gains_json())

        def arrays(d: dict) -> dict:
            out: dict[str, Any] = {}
            for k, v in d.items():
                if k == "poles":
                    p = np.asarray(v, dtype=float).reshape(-1, 2)
                    out[k] = p[:, 0] + 1j * p[:, 1]
                elif isinstance(v, list):
                    out[k] = np.asarray(v, dtype=float if k != "n" else int)
                else:
                    out[k] = v
            return out

        return {k: arrays(v) for k, v in g.items()}

    def run(
        self,
        case: str | None = None,
        controller: Any = "avr",
        *,
        lie: str | None = None,
        anti_windup: bool | None = None,
        omega_ref: str | float | None = None,
        sample_dt: float | None = None,
        constraints: str | Sequence[str] | None = None,
        fault: str | Sequence[str] | None = None,
        trip: str | Sequence[str] | None = None,
        t_fault: float | None = None,
        t_clear: float | None = None,
        t_end: float | None = None,
        machine_model: str | None = None,
        **overrides: Any,
    ) -> Run:
        """One run (``excite run``): ``case`` of the design (or the scenario of
        ``fault``/``trip``/``t_*``), with ``controller`` — a controller's key (``avr``,
        ``pss``, ``lqr``, ``mpc``, ``cmpc`` or a registered family), or an object with
        ``step(t, measurements) -> vc``, a controller written in Python.

        A Python controller is a sampled law: ``step`` is called at each control instant
        t0 + k·``sample_dt`` (default ``[cmpc] sample_dt``) with ``measurements = {name:
        {"delta", "omega", "dw", "e_q_prime", "e_d_prime", "efd", "i_d", "i_q", "p_e",
        "q_e", "v_t"}}`` for each controlled machine (pu on the system base, δ in rad, ω
        and Δω in rad/s) and returns Vc [pu] per controlled machine — a sequence in the
        order of :meth:`controlled_machines`, or a dict keyed by machine name (missing
        machines 0) — held until the next instant. The run's label is ``obj.name`` if it
        has one, else ``python``; ``summary["controller_diagnostics"]`` holds the calls
        and the wall time spent in them.
        """
        study = self._with(overrides, machine_model)
        scenario = dict(
            case=case,
            fault=_names(fault),
            trip=_names(trip),
            t_fault=t_fault,
            t_clear=t_clear,
            t_end=t_end,
        )
        if isinstance(controller, str):
            native = study.run(
                scenario,
                controller=controller,
                lie=lie,
                anti_windup=anti_windup,
                omega_ref=None if omega_ref is None else str(omega_ref),
                sample_dt=sample_dt,
                constraints=None if constraints is None else _names(constraints),
            )
        else:
            given = [
                n
                for n, v in (("lie", lie), ("anti_windup", anti_windup), ("omega_ref", omega_ref), ("constraints", constraints))
                if v is not None
            ]
            if given:
                raise InputError(
                    f"{', '.join(given)}: options of the built-in FBL laws, not of a Python controller"
                )
            label = str(getattr(controller, "name", "python"))
            native = study.run_python(scenario, controller, label, sample_dt)
        return Run(native, study)

    def compare(
        self,
        cases: str | Sequence[str] | None = None,
        controllers: str | Sequence[str] | None = None,
        *,
        machines: str | Sequence[str] | None = None,
        lie: str | Sequence[str] | None = None,
        anti_windup: Sequence[bool] | bool | None = None,
        sample_dt: Sequence[float] | float | None = None,
        constraints: str | Sequence[str] | None = None,
        **overrides: Any,
    ) -> dict:
        """Every case × controller variant on all cores (``excite compare --json``): the
        dict ``{"design", "machines", "runs": [...]}``. ``constraints`` are sets, ``+``
        combining two in one run (``["field", "field+command"]``)."""
        aw = [] if anti_windup is None else ([anti_windup] if isinstance(anti_windup, bool) else list(anti_windup))
        dts = [] if sample_dt is None else ([float(sample_dt)] if isinstance(sample_dt, (int, float)) else [float(x) for x in sample_dt])
        doc = self._with(overrides).compare_json(
            cases=_names(cases),
            controllers=_names(controllers),
            machines=_names(machines),
            lie=_names(lie),
            anti_windup=aw,
            sample_dt=dts,
            constraints=_names(constraints),
        )
        return json.loads(doc)

    def cct(
        self,
        fault: str,
        controllers: str | Sequence[str] = ("avr",),
        *,
        machine_model: str | None = None,
        **options: Any,
    ) -> list[dict]:
        """The critical clearing time of ``fault`` (``bus:N`` or ``line:A-B@F``) for each
        controller (``excite cct --json``): one record per controller, ``{"fault",
        "controller", "cct_s", "stable_s", "unstable_s", "outcome", "criterion",
        "limit_deg", "criteria", "horizon_s", ...}``. ``options``: the search's
        (:data:`SEARCH_DEFAULTS`: ``horizon``, ``criterion``, ``limit_deg``,
        ``criteria``, ``tol``, ``d_min``, ``d_max``, ``t_fault``), the rest ``--set``
        overrides."""
        search, overrides = _search(options)
        doc = self._with(overrides, machine_model).cct_json(fault, _names(controllers), search)
        return json.loads(doc)

    def sweep(
        self,
        faults: str | Sequence[str],
        controllers: str | Sequence[str] = ("avr", "lqr", "mpc", "cmpc"),
        *,
        shard: tuple[int, int] | None = None,
        out: str | os.PathLike[str] | None = None,
        force: bool = False,
        jobs: int | None = None,
        machine_model: str | None = None,
        **options: Any,
    ):
        """The CCT of every fault × controller (``excite sweep``) as a DataFrame with the
        columns of ``sweep.csv``. ``faults``: ``all-buses``, ``all-lines`` or a list of
        ``bus:N`` / ``line:A-B@F``. With ``out`` the sweep folder is kept there
        (resumable: a rerun computes only the missing cells; ``force`` recomputes them);
        ``shard=(i, n)`` computes the cells k with k mod n = i; ``jobs`` worker threads
        (default: all cores). ``options``: the search's (as :meth:`cct`), the rest
        ``--set`` overrides."""
        faults_arg = faults if isinstance(faults, str) else ",".join(faults)
        search, overrides = _search(options)
        study = self._with(overrides, machine_model)

        def go(folder: str):
            path = study.sweep(
                faults_arg,
                _names(controllers),
                folder,
                search,
                shard=None if shard is None else (int(shard[0]), int(shard[1])),
                force=force,
                jobs=jobs,
            )
            return read_sweep(path)

        if out is not None:
            return go(os.fspath(out))
        with tempfile.TemporaryDirectory(prefix="excite-sweep-") as d:
            return go(os.path.join(d, "sweep"))

    def modes(
        self,
        controller: str = "avr",
        *,
        lie: str | None = None,
        all: bool = False,
        **overrides: Any,
    ) -> dict:
        """The small-signal modes at the first case's operating point (``excite modes
        --json``): ``{"design", "case", "controller", "jacobian", "n_states", "modes":
        [{"re", "im", "freq_hz", "zeta", "kind", "participation", ...}], ...}``, the 12
        least damped unless ``all``."""
        return json.loads(self._with(overrides).modes_json(controller, lie, all))
