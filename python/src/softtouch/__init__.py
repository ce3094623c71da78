"""softtouch: sensorless touch and force control of flexible-joint robots, from Python.

The simulator (a rapier flexible-joint 3-DOF arm touching spring-damper surfaces), the core
controller (observer, reaction force observer, D-PD, I-PD, switching, brake), the arm's
rigid-body dynamics and the force-loop gain design of Shimada, Ohishi et al. (AMC 2010), with
numpy arrays in and out. The heavy lifting is in Rust (``softtouch._softtouch``); this module
adds the Python conveniences (results with one array per schema field, pandas, progress bars, executors).

>>> import softtouch
>>> r = softtouch.simulate("concrete", "proposed", duration=5.0)
>>> r.metrics["peak_ratio"]  # doctest: +SKIP
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _softtouch
from ._softtouch import (
    Arm,
    Controller,
    analyze_force_loop,
    design_force_gains,
)
from . import plot
from .log import code_names, read_log

__version__: str = _softtouch.__version__

#: The largest result :func:`simulate` returns, bytes (its numpy arrays): 2 GiB.
MAX_RESULT_BYTES: int = _softtouch.MAX_RESULT_BYTES

#: Where ``simulate(live=True)`` serves the live view: loopback, Foxglove's default port.
LIVE_ADDR: str = _softtouch.LIVE_ADDR

#: Bytes of a result's arrays per control period (from the schema's shapes and dtypes).
RESULT_BYTES_PER_STEP: int = _softtouch.RESULT_BYTES_PER_STEP

__all__ = [
    "Arm",
    "Controller",
    "FAULTS",
    "HOLD_REASONS",
    "LIVE_ADDR",
    "MAX_RESULT_BYTES",
    "METRIC_KEYS",
    "MODES",
    "RECORD_FIELDS",
    "RESULT_BYTES_PER_STEP",
    "Result",
    "analyze_force_loop",
    "default_config",
    "design_force_gains",
    "drive_path",
    "load_config",
    "plot",
    "read_log",
    "run_config",
    "identify",
    "simulate",
    "sweep",
    "urdf_path",
]

#: The one schema of a run's per-sample channels, in order: one dict per field of the
#: simulator's ``Record`` (``softtouch_sim::schema``, derived from its serde fields) with
#: ``name``, ``per_joint`` (shape ``(n, 3)`` if true, else ``(n,)``), ``dtype``
#: (``"float64"``, or ``"uint8"`` for codes), ``unit``, ``description`` and ``codes``
#: (code -> name for ``mode``, ``hold``, ``fault``; None otherwise). :class:`Result`'s
#: arrays, the CLI log's ``/record`` channel and the docs' column lists all come from it.
RECORD_FIELDS: Tuple[Dict[str, Any], ...] = tuple(dict(f) for f in _softtouch.RECORD_FIELDS)

_CODES: Dict[str, Dict[int, str]] = {
    f["name"]: dict(f["codes"]) for f in RECORD_FIELDS if f["codes"] is not None
}

#: Mode names (the core's ``Mode::as_str``) of the codes in ``Result.mode``: index = code.
MODES: Tuple[str, ...] = tuple(_CODES["mode"][c] for c in sorted(_CODES["mode"]))

#: Hold reason names (the core's ``HoldReason::as_str``) by code in ``Result.hold``
#: (0, not holding, has no name).
HOLD_REASONS: Dict[int, str] = _CODES["hold"]

#: Fault kind names (the core's ``Fault::as_str``) by code in ``Result.fault`` (0, no
#: fault, has no name).
FAULTS: Dict[int, str] = _CODES["fault"]

#: The touch benchmark's metric keys (``Result.metrics``; definitions in
#: ``softtouch_sim::metrics``; ``first_contact_s`` and ``switch_s`` are extra).
METRIC_KEYS = (
    "peak_ratio",
    "floor_ratio",
    "separations",
    "separated_s",
    "separations_after_switch",
    "zero_force_s",
    "settle_s",
    "steady_err_ratio",
    "ripple_ratio",
    "est_rms_contact_ratio",
    "est_rms_steady_ratio",
)

#: Per-joint series of a result (shape (n, 3)), from :data:`RECORD_FIELDS`.
JOINT_SERIES: Tuple[str, ...] = tuple(f["name"] for f in RECORD_FIELDS if f["per_joint"])

#: Series of the touching joint or the environment (shape (n,)), from
#: :data:`RECORD_FIELDS` (``time`` excepted).
SCALAR_SERIES: Tuple[str, ...] = tuple(
    f["name"] for f in RECORD_FIELDS if not f["per_joint"] and f["name"] != "time"
)

#: Old names of result series, still readable with a DeprecationWarning: old -> new.
DEPRECATED_SERIES: Dict[str, str] = {"true_external_torque": "contact_torque"}

ConfigLike = Union[Mapping[str, Any], str, "os.PathLike[str]"]


def _cache_dir() -> Path:
    digest = hashlib.sha256(
        (_softtouch.BUNDLED_URDF + _softtouch.BUNDLED_DRIVE).encode()
    ).hexdigest()[:12]
    base = os.environ.get("SOFTTOUCH_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "softtouch"
    )
    for root in (base, os.path.join(tempfile.gettempdir(), "softtouch")):
        d = Path(root) / f"arm3-{digest}"
        try:
            d.mkdir(parents=True, exist_ok=True)
            return d
        except OSError:
            continue
    raise OSError("no writable directory for the bundled URDF (set SOFTTOUCH_CACHE)")


def _bundled_file(name: str, text: str) -> Path:
    p = _cache_dir() / name
    if not p.exists() or p.read_text(encoding="utf-8") != text:
        tmp = p.with_suffix(p.suffix + f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
    return p


def urdf_path() -> Path:
    """Path of the bundled arm's URDF (``arm3.urdf``; its drive file is beside it).

    The files are the ones compiled into the extension, written once to a cache directory
    (``$SOFTTOUCH_CACHE`` or ``~/.cache/softtouch``), so they always match the built code.
    """
    drive_path()
    return _bundled_file("arm3.urdf", _softtouch.BUNDLED_URDF)


def drive_path() -> Path:
    """Path of the bundled arm's drive file (``arm3.drive.toml``)."""
    return _bundled_file("arm3.drive.toml", _softtouch.BUNDLED_DRIVE)


def load_config(config: ConfigLike) -> str:
    """Validates a scenario config and returns it as complete TOML.

    ``config`` is a dict of ``ScenarioConfig`` fields (nested tables as dicts, e.g.
    ``{"env": "custom", "custom": {"contact_stiffness": 1e5}}``), a TOML string, or the path
    of a TOML file (``str`` or ``os.PathLike``). Unknown fields, bad values and unknown names
    raise ``ValueError`` with the simulator's message.
    """
    if isinstance(config, Mapping):
        return _softtouch.config_from_dict(dict(config))
    text, source = _config_text(config)
    return _softtouch.config_from_toml(text, source)


def _config_text(config: ConfigLike) -> Tuple[str, str]:
    """The TOML text of a TOML string or file, and its source name for messages."""
    if isinstance(config, os.PathLike):
        p = Path(config)
        return _read(p), str(p)
    if isinstance(config, str):
        looks_like_path = "\n" not in config and "=" not in config
        if looks_like_path:
            p = Path(config)
            if config.endswith(".toml") or p.is_file():
                return _read(p), str(p)
        return config, "config"
    raise TypeError(
        f"config must be a dict, a TOML string or a path (got {type(config).__name__})"
    )


def _config_fields(config: ConfigLike) -> Dict[str, Any]:
    """The fields `config` sets, as a dict (validated first, with the simulator's messages).

    Not the complete config: a complete config spells out the controller its method
    resolves to, which would then override the controller of a different ``method``."""
    load_config(config)
    if isinstance(config, Mapping):
        return dict(config)
    text, _ = _config_text(config)
    return dict(_softtouch.config_to_dict(text))


def _read(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"config file not found: {p}") from None


def default_config(env: str = "concrete", method: str = "adaptive") -> Dict[str, Any]:
    """The paper's experiment for ``env`` and ``method`` as a complete dict (edit and pass it
    to :func:`simulate` or :func:`sweep`)."""
    return _softtouch.config_to_dict(_softtouch.paper_config(env, method))


class Result:
    """One simulated run: one numpy array per field of :data:`RECORD_FIELDS` (``time``,
    ``link_angle``, ..., ``contact_torque``, ``mode``, ``hold``, ``fault``, ...), as
    attributes, plus ``metrics``, ``config``, ``config_toml``, ``joint_names`` and
    ``touch_joint``. Per-joint arrays have shape ``(n, 3)`` (columns in ``joint_names``
    order), the others ``(n,)``; numbers are float64, codes uint8.

    ``impact`` is the touching joint around first contact at the physics rate (the records
    are at the control rate and miss the impact peak): ``first_contact_s`` (None without
    contact), ``time`` and ``contact_torque`` (every physics step, s and N·m),
    ``control_time`` and ``estimate`` (the sensorless estimate at the control rate),
    ``physics_dt``, ``lead_s`` and ``window_s`` (the window: from ``lead_s`` before first
    contact to ``window_s`` after it). :func:`softtouch.plot.touch` draws it.

    Angles rad, speeds rad/s, torques N·m, currents A, forces N, lengths m (each field's
    unit is in :data:`RECORD_FIELDS`). ``mode`` holds the codes of :data:`MODES`, ``hold``
    of :data:`HOLD_REASONS`, ``fault`` of :data:`FAULTS` (on the joint the fault was found
    on); ``mode_names``, ``hold_names`` and ``fault_names`` give them as names. External
    torques are negative while pushing. Picklable (plain numpy arrays and dicts).
    ``true_external_torque`` is a deprecated alias of ``contact_torque``.
    """

    metrics: Dict[str, Optional[float]]
    config: Dict[str, Any]
    config_toml: str
    joint_names: List[str]
    touch_joint: int
    impact: Dict[str, Any]

    def __init__(
        self,
        series: Mapping[str, np.ndarray],
        metrics: Mapping[str, Optional[float]],
        config: Mapping[str, Any],
        config_toml: str,
        joint_names: Sequence[str],
        touch_joint: int,
        impact: Optional[Mapping[str, Any]] = None,
    ) -> None:
        names = [f["name"] for f in RECORD_FIELDS]
        if set(series) != set(names):
            raise ValueError(
                f"series must be the schema's fields {names} (got {sorted(series)})"
            )
        self._series: Dict[str, np.ndarray] = {n: series[n] for n in names}
        self.metrics = dict(metrics)
        self.config = dict(config)
        self.config_toml = config_toml
        self.joint_names = list(joint_names)
        self.touch_joint = int(touch_joint)
        self.impact = dict(impact) if impact is not None else {"first_contact_s": None}

    @classmethod
    def _from_raw(cls, raw: Mapping[str, Any]) -> "Result":
        return cls(
            series=raw["series"],
            metrics=raw["metrics"],
            config=_softtouch.config_to_dict(raw["config"]),
            config_toml=raw["config"],
            joint_names=raw["joint_names"],
            touch_joint=raw["touch_joint"],
            impact=raw.get("impact"),
        )

    def __getattr__(self, name: str) -> np.ndarray:
        # Only for names not found normally: the schema's series.
        if not name.startswith("_"):
            series = self.__dict__.get("_series")
            if series is not None and name in series:
                return series[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __dir__(self) -> List[str]:
        return sorted(set(super().__dir__()) | set(self.__dict__.get("_series", {})))

    @property
    def true_external_torque(self) -> np.ndarray:
        """Deprecated: ``contact_torque`` (the same array; the simulator's name)."""
        warnings.warn(
            "Result.true_external_torque is deprecated: use Result.contact_torque",
            DeprecationWarning,
            stacklevel=2,
        )
        return self._series["contact_torque"]

    def __len__(self) -> int:
        return int(self._series["time"].shape[0])

    def __repr__(self) -> str:
        c = self.config
        return (
            f"Result(env={c.get('env')!r}, method={c.get('method')!r}, samples={len(self)}, "
            f"metrics={self.metrics})"
        )

    @property
    def touch_mode_names(self) -> List[str]:
        """The touching joint's mode per sample, as names."""
        return [MODES[int(m)] for m in self._series["mode"][:, self.touch_joint]]

    def names(self, field: str) -> np.ndarray:
        """A code series (``"mode"``, ``"hold"``, ``"fault"``) as names: an object array of
        its shape, None where a code has no name (0 = not holding, no fault)."""
        if field not in _CODES:
            raise ValueError(f"{field!r} is not a code series (one of {sorted(_CODES)})")
        return code_names(self._series[field], _CODES[field])

    @property
    def mode_names(self) -> np.ndarray:
        """``mode`` as names (:data:`MODES`), shape (n, 3)."""
        return self.names("mode")

    @property
    def hold_names(self) -> np.ndarray:
        """``hold`` as names (:data:`HOLD_REASONS`; None = not holding), shape (n, 3)."""
        return self.names("hold")

    @property
    def fault_names(self) -> np.ndarray:
        """``fault`` as names (:data:`FAULTS`; None = no fault), shape (n, 3)."""
        return self.names("fault")

    def series(self) -> Dict[str, np.ndarray]:
        """All time series by name, in :data:`RECORD_FIELDS` order."""
        return dict(self._series)

    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` indexed by time (s); per-joint series become one column per
        joint named ``"<series>.<joint>"``, e.g. ``"contact_torque.joint3"``.
        Needs pandas (``pip install softtouch[pandas]``)."""
        try:
            import pandas as pd  # type: ignore[import-untyped,unused-ignore]
        except ImportError as e:  # pragma: no cover - exercised only without pandas
            raise ImportError("to_pandas() needs pandas: pip install softtouch[pandas]") from e
        cols: Dict[str, np.ndarray] = {}
        for f in RECORD_FIELDS:
            n = f["name"]
            a = self._series[n]
            if f["per_joint"]:
                for j, jn in enumerate(self.joint_names):
                    cols[f"{n}.{jn}"] = a[:, j]
            elif n != "time":
                cols[n] = a
        return pd.DataFrame(cols, index=pd.Index(self._series["time"], name="time"))


#: An identified model: the dict :func:`identify` returns, its TOML text, or a file's path.
ModelLike = Union[Mapping[str, Any], str, "os.PathLike[str]"]


def _model_text(model: ModelLike) -> str:
    if isinstance(model, Mapping):
        if not isinstance(model.get("toml"), str):
            raise ValueError(
                "model: a dict must be what softtouch.identify returns (with its 'toml' key)"
            )
        return str(model["toml"])
    if isinstance(model, os.PathLike):
        return _read(Path(model))
    if isinstance(model, str):
        if "\n" not in model and "=" not in model:
            return _read(Path(model))
        return model
    raise TypeError(
        f"model must be a dict from identify(), a TOML string or a path (got {type(model).__name__})"
    )


def run_config(config: ConfigLike, model: Optional[ModelLike] = None) -> Result:
    """Runs one scenario config (see :func:`load_config`). A top-level, picklable function:
    this is what :func:`sweep` submits to an executor. ``model``: the controller's model of
    the arm from :func:`identify` instead of the URDF (see :func:`simulate`)."""
    text = _model_text(model) if model is not None else None
    return Result._from_raw(_softtouch.run(load_config(config), text))


def identify(
    mode: str = "links",
    model_error: Optional[Mapping[str, float]] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    amplitude: Optional[Sequence[float]] = None,
    centre: Optional[Sequence[float]] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
) -> Dict[str, Any]:
    """Calibrates the simulated arm's model from its own motor currents and angles, as
    ``softtouch identify`` does (``docs/identification.md``), and returns the identified
    model as a dict (the file's fields; ``"toml"``: the file's text, what ``simulate(model=...)``
    takes).

    The arm is driven through an excitation trajectory in free space (``duration`` s,
    default 60; ``amplitude`` and ``centre`` in rad per joint, default ``[0.5, 0.6, 0.8]``
    about ``[0, 0, 0]``, checked against the URDF's joint and speed limits) with the sim's
    sensor noise (``seed``), and fitted by least squares. ``mode``: ``"links"`` (the base
    gravity parameters of the links and the friction per joint) or ``"payload"`` (a
    payload's mass and centre of mass over the prior's links, and the friction).
    ``model_error``: ``{"mass": F, "friction": F}`` scale the prior model's link masses and
    Coulomb friction, ``{"payload": KG}`` loads the simulated arm with an unknown payload at
    the tool. With ``out`` the file is also written there. A parameter the excitation does
    not determine, and any bad value, raise ``ValueError`` naming it.
    """
    text = _softtouch.identify(
        mode,
        dict(model_error) if model_error is not None else None,
        duration,
        seed,
        [float(a) for a in amplitude] if amplitude is not None else None,
        [float(c) for c in centre] if centre is not None else None,
    )
    if out is not None:
        Path(out).write_text(text, encoding="utf-8")
    d: Dict[str, Any] = _softtouch.config_to_dict(text)
    d["toml"] = text
    return d


def simulate(
    env: Optional[str] = None,
    method: Optional[str] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    config: Optional[ConfigLike] = None,
    model: Optional[ModelLike] = None,
    live: Union[bool, str] = False,
    live_speed: float = 1.0,
) -> Result:
    """Runs the paper's experiment on the simulated arm and returns a :class:`Result`.

    ``model``: the controller's model of the arm from :func:`identify` (its dict, the file's
    TOML text or its path) instead of the URDF; the config's ``model_error`` still applies
    (``payload_mass`` on the simulated arm, the scales on top of that model).

    Without ``config``: environment ``env`` (default ``"concrete"``; also ``"styrofoam"``,
    ``"cardboard"``, ``"none"``, ``"custom"``), method ``method`` (default ``"adaptive"``,
    the adaptive contact loop; the paper's are ``"position"``, ``"hybrid"``, ``"init"``,
    ``"brake"`` and ``"proposed"``), ``duration`` s (default
    10) and noise ``seed`` (default 0). With ``config`` (dict, TOML string or path), the
    config is the base and any of ``env``, ``method``, ``duration``, ``seed`` given
    overrides it; the controller is then ``method``'s, with the fields the config's
    ``controller`` table sets on top (a complete config, such as ``default_config()`` or
    ``Result.config_toml``, sets them all, so it keeps its controller whatever ``method``).
    Bad names or values raise ``ValueError``, as does a run whose result would exceed
    ``MAX_RESULT_BYTES`` (2 GiB of arrays: ``RESULT_BYTES_PER_STEP`` bytes per control
    period, from the schema: about 6 million periods; the message gives the size). The
    simulation runs on a Rust thread with the GIL released; Ctrl-C stops it within a control period (at most 10,000
    physics steps, tens of ms) and raises ``KeyboardInterrupt``.

    ``live``: also serve the run as it goes on a Foxglove WebSocket server, as ``softtouch
    run --live`` does (the log's topics: ``/joint_states``, ``/record``, ``/force_reference``,
    ``/robot_description``, ``/tf``, ``/scene``); ``True`` serves on :data:`LIVE_ADDR`
    (``127.0.0.1:8765``, loopback only), a ``"HOST:PORT"`` string (an IP address) there.
    The run is then paced to ``live_speed`` simulated seconds per wall-clock second (1: real
    time, 2: twice as fast) and the server stops when the run returns or is interrupted.
    A bad address, a port in use, or a ``live_speed`` that is not a positive finite number
    raise ``ValueError``.
    """
    addr = _live_addr(live)
    if env is not None or method is not None:
        # Checks the names first, for the simulator's precise message.
        _softtouch.paper_config(env or "concrete", method or "adaptive")
    base: Dict[str, Any] = _config_fields(config) if config is not None else {}
    for key, value in (("env", env), ("method", method), ("duration", duration), ("seed", seed)):
        if value is not None:
            base[key] = value
    if addr is None:
        return run_config(base, model)
    text = _model_text(model) if model is not None else None
    return Result._from_raw(_softtouch.run(load_config(base), text, addr, float(live_speed)))


def _live_addr(live: Union[bool, str, None]) -> Optional[str]:
    """The address ``simulate(live=...)`` serves on, or None for no live view."""
    if live is None or live is False:
        return None
    if live is True:
        return LIVE_ADDR
    if isinstance(live, str):
        return live
    raise TypeError(f"live must be a bool or a 'HOST:PORT' string (got {live!r})")


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled or total == 0:
        return None
    try:
        from tqdm.auto import tqdm  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        return None
    return tqdm(total=total, desc="softtouch sweep", unit="run")


def sweep(
    configs: Iterable[ConfigLike],
    workers: Optional[int] = None,
    executor: Optional[concurrent.futures.Executor] = None,
    progress: bool = True,
) -> List[Result]:
    """Runs many scenarios and returns their results in the order of ``configs``.

    By default on ``workers`` Rust threads (default: one per core) with the GIL released;
    Ctrl-C stops the threads, drops the results and raises ``KeyboardInterrupt``. With
    ``executor`` (any ``concurrent.futures.Executor``, e.g. a ``ProcessPoolExecutor`` or a
    Dask ``client.get_executor()``) each config is submitted as ``run_config(toml)``; configs
    and results pickle. A progress bar is shown when tqdm is installed and ``progress`` is
    true (``tqdm.auto``: a widget in notebooks, text in terminals). Every config is
    validated before anything runs.
    """
    tomls = []
    for i, c in enumerate(configs):
        try:
            tomls.append(load_config(c))
        except ValueError as e:
            raise ValueError(f"configs[{i}]: {e}") from None
    bar = _progress_bar(len(tomls), progress)
    try:
        if executor is None:
            if workers is not None and (not isinstance(workers, int) or workers < 1):
                raise ValueError(f"workers must be an int >= 1 (got {workers!r})")
            tick: Optional[Callable[[], Any]] = (lambda: bar.update(1)) if bar else None
            raws = _softtouch.sweep(tomls, workers, tick)
            return [Result._from_raw(r) for r in raws]
        return _sweep_executor(tomls, executor, bar)
    finally:
        if bar is not None:
            bar.close()


def _sweep_executor(
    tomls: Sequence[str], executor: concurrent.futures.Executor, bar: Any
) -> List[Result]:
    futures = [executor.submit(run_config, t) for t in tomls]
    index = {f: i for i, f in enumerate(futures)}
    out: List[Optional[Result]] = [None] * len(futures)
    try:
        for f in concurrent.futures.as_completed(futures):
            out[index[f]] = f.result()
            if bar is not None:
                bar.update(1)
    except BaseException:
        for f in futures:
            f.cancel()
        # Runs already going on threads of this process (a ThreadPoolExecutor) would go on
        # to their end: stop them at their next control period. Process pools get the
        # SIGINT of a terminal's Ctrl-C themselves; remote workers (Dask) finish their runs.
        _softtouch.cancel_running()
        raise
    return [r for r in out if r is not None]
