"""wingstrike: insect wings with a costal-break hinge striking vegetation, from Python.

The functions mirror the command line (``wingstrike pulse``, ``run``, ``ensemble`` ...) and
run the same Rust library with the GIL released. Every result carries ``data``, the dict the
CLI prints with ``--json`` (the same serialiser: the same numbers, bit for bit), and its time
series as NumPy arrays and its tables as pandas DataFrames (dicts of NumPy arrays when pandas
is not installed). Units are SI throughout (angles in radians unless a name ends in ``_deg``);
column names carry their unit as the CSV files do (``base_moment_nm``, ``t_s``).

Wings and scenes are given as a file path or as a dict of the file's TOML document; both go
through the same reader, so a bad value raises :class:`WingstrikeError` (a ``ValueError``)
naming the file (or ``wing (dict)``), the field and the reason.

>>> import wingstrike as ws
>>> r = ws.pulse(case="buckle", td_frac=0.02, theta_c_deg=5)
>>> r.data["angular_impulse"], r.series["base_moment_nm"].max()
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import WingstrikeError

__version__: str = _native.__version__
WingstrikeError.__module__ = "wingstrike"

__all__ = [
    "WingstrikeError",
    "Result",
    "PulseRun",
    "SceneRun",
    "EnsembleRun",
    "Sandbox",
    "presets",
    "modal",
    "convergence",
    "pulse",
    "sweep",
    "static_test",
    "fit",
    "paper",
    "clearance",
    "hinge_dissipation",
    "run_scene",
    "compare",
    "ensemble",
    "merge",
    "show_run",
]

PathLike = Union[str, "os.PathLike[str]"]
#: A wing or scene: a TOML file's path, or the file's document as a dict.
Document = Union[PathLike, Mapping[str, Any]]

try:  # pandas is optional: tables are DataFrames with it, dicts of arrays without
    import pandas as _pd
except ImportError:  # pragma: no cover - exercised where pandas is absent
    _pd = None


def _plain(v: Any) -> Any:
    """JSON for what a dict may hold besides plain values: NumPy scalars and arrays, paths."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    raise TypeError(f"{type(v).__name__} is not a TOML value")


def _document(doc: Optional[Document], what: str):
    """(file, json) of a wing or scene argument."""
    if doc is None:
        return None, None
    if isinstance(doc, Mapping):
        try:
            return None, json.dumps(doc, default=_plain, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise WingstrikeError(f"{what} (dict): {e}") from None
    return os.fspath(doc), None


def _out(out: Optional[PathLike]) -> Optional[str]:
    return None if out is None else os.fspath(out)


def _column(values: List[Any]) -> np.ndarray:
    """A column as a float array when every value is a number (None as NaN), else as objects."""
    if values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values):
        return np.array([np.nan if v is None else v for v in values], dtype=float)
    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    return np.array(values, dtype=object)


def _table(rows: Iterable[Mapping[str, Any]]):
    """Records with scalar fields as a DataFrame (or a dict of arrays); list- and dict-valued
    fields are left out (they stay in ``data``)."""
    rows = list(rows)
    keys: List[str] = []
    for r in rows:
        for k, v in r.items():
            if k not in keys and not isinstance(v, (list, dict)):
                keys.append(k)
    cols = {k: _column([r.get(k) for r in rows]) for k in keys}
    return _frame(cols)


def _frame(cols: Dict[str, np.ndarray]):
    if _pd is not None:
        return _pd.DataFrame(cols)
    return cols


def _csv_table(text: str):
    """A CSV (the CLI's results.csv) as a table: numeric columns as floats, the rest as text."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    head, body = rows[0], rows[1:]
    cols: Dict[str, np.ndarray] = {}
    for j, name in enumerate(head):
        raw = [r[j] for r in body]
        try:
            cols[name] = np.array([float(x) if x != "" else np.nan for x in raw], dtype=float)
        except ValueError:
            cols[name] = np.array(raw, dtype=object)
    return _frame(cols)


class Result(Mapping[str, Any]):
    """A study's result. ``data`` is the dict ``wingstrike <command> --json`` prints; the result
    reads as that dict too (``r["peak_stress"]``). ``tables`` holds its record lists as
    DataFrames (or dicts of arrays)."""

    def __init__(self, data: Dict[str, Any], tables: Optional[Dict[str, Any]] = None):
        self.data = data
        self.tables = tables or {}

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def __iter__(self):
        return iter(self.data)

    def __len__(self) -> int:
        return len(self.data)

    def __repr__(self) -> str:
        keys = ", ".join(list(self.data)[:6])
        return f"{type(self).__name__}({keys}, ...; tables: {', '.join(self.tables) or 'none'})"


class PulseRun(Result):
    """One half-sine tip pulse (paper §4.2).

    ``data``: the summary (``pulse --json``): ΔL ``angular_impulse`` [N m s], ``peak_moment``
    [N m], ``peak_stress`` [Pa] and its place ``peak_stress_x`` [m], the energy and momentum
    balances, ...

    ``series`` (with ``series=True``): one row per time step plus t = 0 (``steps + 1`` rows):
    ``t_s``, ``t_over_td``, ``force_n``, ``base_moment_nm``, ``clamp_moment_nm``,
    ``hinge_angle_rad``, ``hinge_buckled`` (0 intact, 1 buckled), ``tip_deflection_m``.
    ``x_nodes_m``: the nodes, shape (elements + 1,). ``stress_map_pa``: σ at the nodes, shape
    (steps + 1, elements + 1).
    """

    def __init__(self, data, arrays):
        super().__init__(data)
        self._arrays = arrays
        self._series = None
        self.x_nodes_m = None if arrays is None else arrays.pop("x_nodes_m")
        self.stress_map_pa = None if arrays is None else arrays.pop("stress_map_pa")

    @property
    def series(self):
        """The time series (a DataFrame, made on first access from the arrays), or None."""
        if self._series is None and self._arrays is not None:
            self._series = _frame(self._arrays)
        return self._series


class SceneRun(Result):
    """A scene run (``run --json`` as ``data``).

    ``timeseries``: the kept samples (every ``data["recorded_every_steps"]`` coupled steps),
    with the columns of ``timeseries.csv``: ``t_s``, ``stroke_angle_rad``, ``base_moment_nm``,
    ``clamp_moment_nm``, ``hinge_angle_rad``, ``hinge_buckled``, ``tip_deflection_m``,
    ``peak_stress_so_far_pa``, ``body_omega_rad_s`` (in flight or on a rigid body ``root_d{x,y,z}_m``), then per
    tracked obstacle ``<name>_force_n``, ``_contact_x_m``, ``_pos_{x,y,z}_m``.
    ``collisions``: one row per strike (the scalars of ``data["collisions"]``).
    ``force_histories[i]``, ``moment_histories[i]``: strike ``i``'s transverse force on the
    wing and base reaction moment at every FE substep, shape (n, 2): t [s], F [N] or M [N m]
    (empty when ``record.max_strike_histories`` strikes were kept already).
    """

    def __init__(self, data, header, rows, histories=()):
        super().__init__(data, {"collisions": _table(data["collisions"])})
        self.timeseries = _frame({h: rows[:, j] for j, h in enumerate(header)})
        self.collisions = self.tables["collisions"]
        self.force_histories = [f for f, _ in histories]
        self.moment_histories = [m for _, m in histories]


class EnsembleRun(Result):
    """An ensemble (``ensemble --json`` as ``data``; None for a shard, whose statistics come
    from :func:`merge`). ``results``: results.csv, one row per run (``run_id``, ``draw``,
    ``status``, the varied fields by path, the metrics, ``message``). ``cases``: the per-case
    statistics flattened, one row per (case, metric). ``directory``: where the files are."""

    def __init__(self, data, csv_text, directory):
        cases = []
        for c in (data or {}).get("cases", []):
            ctx = {p: v for p, v in c["case"]}
            for name, st in c["metrics"]:
                counts = {k: c[k] for k in ("runs", "ok", "failed", "overstrained")}
                cases.append({**ctx, **counts, "metric": name, **st})
        super().__init__(data or {}, {"cases": _table(cases)})
        self.results = _csv_table(csv_text)
        self.cases = self.tables["cases"]
        self.directory = directory


def _loads(text: str) -> Dict[str, Any]:
    return json.loads(text)


def _opts(command: str, options: Mapping[str, Any]) -> str:
    """A command's options (keyword arguments) as the JSON object the library's options type
    reads: its defaults fill what is not given, an unknown or ill-typed option is refused by
    name."""
    try:
        return json.dumps(dict(options), default=_plain, allow_nan=True)
    except (TypeError, ValueError) as e:
        raise WingstrikeError(f"{command}: {e}") from None


def _options_doc(command: str) -> str:
    """The options of ``command`` with their defaults, from the library (the one source)."""
    defaults = json.loads(_native.option_defaults(command))
    lines = [f"    ``{k}`` = {v!r}" for k, v in defaults.items()]
    return (
        f"\n\n    Options (keyword arguments; ``wingstrike {command} --help`` describes them),"
        " with their defaults:\n\n" + "\n".join(lines) + "\n"
    )


def _documented(command: str):
    def deco(f):
        f.__doc__ = (f.__doc__ or "") + _options_doc(command)
        return f

    return deco


def presets() -> List[str]:
    """The built-in wings (``preset=``)."""
    return list(_native.presets())


@_documented("modal")
def modal(
    wing: Optional[Document] = None,
    *,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """Natural frequencies, FE beside exact, of the homogeneous, intact and buckled wing
    (Fig. 7). ``tables["frequencies"]``: one row per configuration and mode (``fe_hz``,
    ``exact_hz``). ``out``: also the CLI's CSVs and figure there."""
    f, j = _document(wing, "wing")
    d = _loads(_native.modal(f, j, preset, _opts("modal", options), _out(out)))
    rows = [
        {"configuration": c["name"], "mode": k + 1, "fe_hz": fe, "exact_hz": ex}
        for c in d["configurations"]
        for k, (fe, ex) in enumerate(zip(c["fe_hz"], c["exact_hz"]))
    ]
    return Result(d, {"frequencies": _table(rows)})


@_documented("convergence")
def convergence(
    wing: Optional[Document] = None,
    *,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """Fig. 3: frequencies 1-4 against element count, and the dynamic convergence of a
    buckling run."""
    f, j = _document(wing, "wing")
    return Result(
        _loads(_native.convergence(f, j, preset, _opts("convergence", options), _out(out)))
    )


@_documented("pulse")
def pulse(
    case: str,
    td_frac: float,
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
    series: bool = True,
    out: Optional[PathLike] = None,
    **options: Any,
) -> PulseRun:
    """One half-sine tip pulse (paper §4.2), as ``wingstrike pulse``.

    ``case``: ``"homog"`` (no costal break), ``"cb"`` (never buckles) or ``"buckle"``.
    ``td_frac``: the pulse duration T_d as a fraction of the wingbeat period (0.02 = 2 %).
    ``series=False`` skips the time series (the summary alone, as ``pulse --json``). ``out``:
    the CLI's files."""
    f, j = _document(wing, "wing")
    o = _opts("pulse", {"case": case, "td_frac": td_frac, **options})
    s, arrays = _native.pulse(f, j, preset, o, series, _out(out))
    return PulseRun(_loads(s), arrays)


@_documented("sweep")
def sweep(
    wing: Optional[Document] = None,
    *,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """Fig. 8: the θc sweep for T_d = 1, 2 and 10 % beside the cb and homog wings.
    ``tables["points"]``: one row per (td_frac, θc) with the reductions against homog [%]."""
    f, j = _document(wing, "wing")
    d = _loads(_native.sweep(f, j, preset, _opts("sweep", options), _out(out)))
    rows = [{"td_frac": s["td_frac"], **p} for s in d["series"] for p in s["points"]]
    return Result(d, {"points": _table(rows)})


@_documented("static")
def static_test(
    test: str,
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """A static test, as ``wingstrike static``: ``"trimmed"`` or ``"intact"`` (Fig. 6: the
    base turned in steps into a load cell at ``load_cell_x`` [m], loading then unloading;
    ``tables["steps"]``), or ``"tip-load"`` (a dead tip force ``tip_force_n`` on the
    ``case`` ``"homog"``, ``"cb"`` or ``"buckled"`` wing, beside the exact solution).
    ``rate_deg_per_s``: the intact protocol run dynamically."""
    f, j = _document(wing, "wing")
    o = _opts("static", {"test": test, **options})
    d = _loads(_native.static_test(f, j, preset, o, _out(out)))
    tables = {"steps": _table(d["steps"])} if "steps" in d else {}
    return Result(d, tables)


def fit(
    trimmed: PathLike,
    trimmed_load_cell_x: float,
    intact: PathLike,
    intact_load_cell_x: float,
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
) -> Result:
    """Table 1: E from the trimmed test, then k_T, α and θc from the intact test (CSV files
    ``base_angle_deg,force_n,phase``); the load cells' positions [m]."""
    f, j = _document(wing, "wing")
    return Result(
        _loads(
            _native.fit(
                f, j, preset, os.fspath(trimmed), trimmed_load_cell_x, os.fspath(intact),
                intact_load_cell_x, _out(out),
            )
        )
    )


def paper(
    out: PathLike = "report",
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
) -> Result:
    """Every study of the paper and the reproduction table, written into ``out``."""
    f, j = _document(wing, "wing")
    d = _loads(_native.paper(f, j, preset, os.fspath(out)))
    return Result(d, {"reproduction": _table(d.get("reproduction", []))})


@_documented("clearance")
def clearance(
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """The paper's open question (§5): the base turns the wing (large deflection) into a post
    at r = ``radius_frac``·L; does buckling clear it with a smaller base angle and a lower peak
    stress? ``tables["cases"]``: homog, cb and a buckling wing per θc (``cleared``,
    ``clear_base_angle_deg``, ``peak_stress``, ...)."""
    f, j = _document(wing, "wing")
    d = _loads(_native.clearance(f, j, preset, _opts("clearance", options), _out(out)))
    return Result(d, {"cases": _table(d["cases"])})


@_documented("hinge-dissipation")
def hinge_dissipation(
    *,
    wing: Optional[Document] = None,
    preset: str = "yellowjacket-dried",
    out: Optional[PathLike] = None,
    **options: Any,
) -> Result:
    """A rate-dependent costal break: Fig. 8's pulses over the hinge dashpot ratio ζ_h and the
    snap fraction, and a clearance case over ζ_h (``no_clearance=True``: pulses only).
    ``tables["pulses"]``, ``tables["clearance"]``."""
    f, j = _document(wing, "wing")
    o = _opts("hinge-dissipation", options)
    d = _loads(_native.hinge_dissipation(f, j, preset, o, _out(out)))
    return Result(d, {"pulses": _table(d["pulses"]), "clearance": _table(d["clearance"])})


@_documented("run")
def run_scene(scene: Document, *, out: Optional[PathLike] = None, **options: Any) -> SceneRun:
    """Runs a scene (the FE wing flapped into Rapier obstacles), as ``wingstrike run``.

    A run that stops early (a blow-up, an unresolved contact) raises :class:`WingstrikeError`
    with the partial :class:`SceneRun` as ``e.result``; ``out`` then keeps what it had."""
    f, j = _document(scene, "scene")
    o = _opts("run", options)
    s, header, rows, histories, failure = _native.run_scene(f, j, _out(out), o)
    r = SceneRun(_loads(s), header, rows, histories)
    if failure is not None:
        # the run's own error (source, field, reason, kind, details) with the partial result
        failure.result = r
        raise failure
    return r


def compare(scene: Document, *, out: Optional[PathLike] = None) -> Result:
    """Each collision of a scene beside the half-sine pulse of the same impulse and duration,
    as ``wingstrike compare``. ``tables["collisions"]``: one row per strike, the contact's and
    the pulse's values side by side (``contact.angular_impulse``, ``half_sine.angular_impulse``,
    ``contact_minus_free_flight.peak_moment``, ...); the readable differences stay in
    ``data["collisions"][i]["differences"]``."""
    f, j = _document(scene, "scene")
    d = _loads(_native.compare(f, j, _out(out)))
    rows = []
    for c in d["collisions"]:
        row: Dict[str, Any] = {}
        for part in ("contact", "half_sine", "contact_minus_free_flight"):
            for k, v in (c.get(part) or {}).items():
                row[f"{part}.{k}"] = v
        rows.append(row)
    return Result(d, {"collisions": _table(rows)})


def ensemble(
    file: PathLike, *, out: Optional[PathLike] = None, shard: Optional[str] = None
) -> EnsembleRun:
    """Runs an ensemble file (grid axes and random draws over a base scene, pulse or clearance
    case) in parallel, as ``wingstrike ensemble FILE --out DIR``; resumes what a killed run
    left in ``out``. ``shard="K/N"`` (or ``"slurm"``) runs one share; :func:`merge` joins them.
    Without ``out`` it runs in a temporary directory, removed afterwards."""
    if out is None:
        with tempfile.TemporaryDirectory(prefix="wingstrike-ensemble-") as d:
            s, csv_text = _native.ensemble(os.fspath(file), d, shard)
            return EnsembleRun(None if s is None else _loads(s), csv_text, None)
    s, csv_text = _native.ensemble(os.fspath(file), os.fspath(out), shard)
    return EnsembleRun(None if s is None else _loads(s), csv_text, os.fspath(out))


def merge(directory: PathLike) -> EnsembleRun:
    """Merges an ensemble's shards in ``directory`` (refusing a missing, duplicated or foreign
    one), as ``wingstrike merge``."""
    s, csv_text = _native.merge(os.fspath(directory))
    return EnsembleRun(_loads(s), csv_text, os.fspath(directory))


def show_run(file: PathLike, run_id: int) -> str:
    """Run ``run_id``'s fully resolved document (TOML)."""
    return _native.show_run(os.fspath(file), run_id)


#: An observer: called with the sandbox every ``every`` steps; returning ``False`` stops the run.
Observer = Callable[["Sandbox"], Optional[bool]]


class Sandbox:
    """A scene stepped from Python: the FE wing, the Rapier world and the observers of
    ``wingstrike run``, with the loop in your hands.

    >>> sb = Sandbox("scenes/single-stem.toml")
    >>> peak = []
    >>> sb.run(observers=[lambda s: peak.append(s.state()["base_moment_nm"])], every=100)
    >>> sb.summary()["collisions"]

    :meth:`step` releases the GIL, so sandboxes in threads run side by side.
    """

    def __init__(self, scene: Document):
        f, j = _document(scene, "scene")
        self._sb = _native.NativeSandbox(f, j)

    @property
    def t(self) -> float:
        """Time [s]."""
        return self._sb.t

    @property
    def steps_done(self) -> int:
        return self._sb.steps_done

    @property
    def total_steps(self) -> int:
        """Coupled steps of the scene's duration."""
        return self._sb.total_steps

    @property
    def dt_s(self) -> float:
        """The coupled step [s]."""
        return self._sb.dt_s

    @property
    def done(self) -> bool:
        return self._sb.steps_done >= self._sb.total_steps

    @property
    def obstacle_names(self) -> List[str]:
        """The tracked obstacles (the time series' per-obstacle columns)."""
        return list(self._sb.obstacle_names)

    def estimate(self) -> str:
        """What the run will cost on this machine (steps, seconds, memory)."""
        return self._sb.estimate

    def checkpoint(self, path: Union[str, os.PathLike]) -> None:
        """Writes the sandbox's whole state to ``path`` (atomically); :meth:`resume` goes on
        from it bit for bit (its scene and the files it names must be unchanged)."""
        self._sb.checkpoint(os.fspath(path))

    @classmethod
    def resume(cls, path: Union[str, os.PathLike]) -> "Sandbox":
        """The sandbox a :meth:`checkpoint` wrote."""
        sb = cls.__new__(cls)
        sb._sb = _native.NativeSandbox.resume(os.fspath(path))
        return sb

    def step(self, n: int = 1) -> int:
        """Up to ``n`` coupled steps (fewer at the scene's end); returns the steps taken."""
        return self._sb.step(n)

    def run(self, observers: Sequence[Observer] = (), every: int = 1) -> Dict[str, Any]:
        """Steps to the end, calling each observer every ``every`` steps (an observer that
        returns ``False`` stops the run there); then :meth:`finish`."""
        if every < 1:
            raise WingstrikeError("Sandbox.run: field `every`: must be at least 1")
        while not self.done:
            self.step(every)
            if any(o(self) is False for o in observers):
                break
        return self.finish()

    def state(self) -> Dict[str, Any]:
        """The state now: the time-series columns (``t_s``, ``base_moment_nm``,
        ``hinge_angle_rad``, ``tip_deflection_m``, ...), ``wing_nodes_m`` (the FE nodes in the
        root frame, shape (elements + 1, 2): along the span, across it) and ``contacts``
        (obstacle index, point [m], force on the obstacle [N])."""
        header, row, nodes, contacts = self._sb.state()
        s: Dict[str, Any] = dict(zip(header, row))
        s["wing_nodes_m"] = nodes
        s["contacts"] = contacts
        return s

    def timeseries(self):
        """The kept samples so far (the columns of :attr:`SceneRun.timeseries`)."""
        header, rows = self._sb.timeseries()
        return _frame({h: rows[:, j] for j, h in enumerate(header)})

    def summary(self) -> Dict[str, Any]:
        """The summary so far (``run --json``'s fields)."""
        return _loads(self._sb.summary())

    def finish(self) -> Dict[str, Any]:
        """Closes the strikes still open; the summary (status ``failed`` after a failed step)."""
        return _loads(self._sb.finish())
