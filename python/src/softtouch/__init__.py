"""softtouch: sensorless touch and force control of flexible-joint robots, from Python.

The simulator (a rapier flexible-joint 3-DOF arm touching spring-damper surfaces), the core
controller (observer, reaction force observer, D-PD, I-PD, switching, brake), the arm's
rigid-body dynamics and the force-loop gain design of Shimada, Ohishi et al. (AMC 2010), with
numpy arrays in and out. The heavy lifting is in Rust (``softtouch._softtouch``); this module
adds the Python conveniences (results as dataclasses, pandas, progress bars, executors).

>>> import softtouch
>>> r = softtouch.simulate("concrete", "proposed", duration=5.0)
>>> r.metrics["peak_ratio"]  # doctest: +SKIP
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _softtouch
from ._softtouch import (
    Arm,
    Controller,
    analyze_force_loop,
    design_force_gains,
)
from .log import read_log

__version__: str = _softtouch.__version__

#: The largest result :func:`simulate` returns, bytes (its numpy arrays): 2 GiB.
MAX_RESULT_BYTES: int = _softtouch.MAX_RESULT_BYTES

__all__ = [
    "Arm",
    "Controller",
    "MAX_RESULT_BYTES",
    "METRIC_KEYS",
    "MODES",
    "Result",
    "analyze_force_loop",
    "default_config",
    "design_force_gains",
    "drive_path",
    "load_config",
    "read_log",
    "run_config",
    "simulate",
    "sweep",
    "urdf_path",
]

#: Mode codes in ``Result.mode``: index = code.
MODES = ("position", "force", "hold", "fault")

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

#: Per-joint series of a result (shape (n, 3)).
JOINT_SERIES = (
    "link_angle",
    "link_speed",
    "motor_angle",
    "measured_motor_angle",
    "current_command",
    "measured_current",
    "reference",
    "est_link_angle",
    "est_link_speed",
    "est_external_torque",
    "true_external_torque",
    "mode",
)

#: Series of the touching joint or the environment (shape (n,)).
SCALAR_SERIES = (
    "w_int",
    "w_ffb",
    "w_pfb",
    "brake",
    "speed_ref",
    "contact_force",
    "plate_deflection",
    "penetration",
    "yielded_depth",
)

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
    if isinstance(config, os.PathLike):
        p = Path(config)
        return _softtouch.config_from_toml(_read(p), str(p))
    if isinstance(config, str):
        looks_like_path = "\n" not in config and "=" not in config
        if looks_like_path:
            p = Path(config)
            if config.endswith(".toml") or p.is_file():
                return _softtouch.config_from_toml(_read(p), str(p))
        return _softtouch.config_from_toml(config, "config")
    raise TypeError(
        f"config must be a dict, a TOML string or a path (got {type(config).__name__})"
    )


def _read(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"config file not found: {p}") from None


def default_config(env: str = "concrete", method: str = "adaptive") -> Dict[str, Any]:
    """The paper's experiment for ``env`` and ``method`` as a complete dict (edit and pass it
    to :func:`simulate` or :func:`sweep`)."""
    return _softtouch.config_to_dict(_softtouch.paper_config(env, method))


@dataclasses.dataclass(eq=False)
class Result:
    """One simulated run. Arrays are float64; per-joint arrays have shape ``(n, 3)``
    (columns in ``joint_names`` order), the others ``(n,)``.

    Angles rad, speeds rad/s, torques N·m, currents A, forces N, lengths m. ``mode`` holds
    the codes of :data:`MODES` (0 position, 1 force, 2 hold, 3 fault). External torques are
    negative while pushing. Picklable (plain numpy arrays and dicts).
    """

    time: np.ndarray
    link_angle: np.ndarray
    link_speed: np.ndarray
    motor_angle: np.ndarray
    measured_motor_angle: np.ndarray
    current_command: np.ndarray
    measured_current: np.ndarray
    reference: np.ndarray
    est_link_angle: np.ndarray
    est_link_speed: np.ndarray
    est_external_torque: np.ndarray
    true_external_torque: np.ndarray
    mode: np.ndarray
    w_int: np.ndarray
    w_ffb: np.ndarray
    w_pfb: np.ndarray
    brake: np.ndarray
    speed_ref: np.ndarray
    contact_force: np.ndarray
    plate_deflection: np.ndarray
    penetration: np.ndarray
    yielded_depth: np.ndarray
    metrics: Dict[str, Optional[float]]
    config: Dict[str, Any]
    config_toml: str
    joint_names: List[str]
    touch_joint: int

    @classmethod
    def _from_raw(cls, raw: Mapping[str, Any]) -> "Result":
        series = raw["series"]
        return cls(
            **series,
            metrics=dict(raw["metrics"]),
            config=_softtouch.config_to_dict(raw["config"]),
            config_toml=raw["config"],
            joint_names=list(raw["joint_names"]),
            touch_joint=int(raw["touch_joint"]),
        )

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __repr__(self) -> str:
        c = self.config
        return (
            f"Result(env={c.get('env')!r}, method={c.get('method')!r}, samples={len(self)}, "
            f"metrics={self.metrics})"
        )

    @property
    def touch_mode_names(self) -> List[str]:
        """The touching joint's mode per sample, as names."""
        return [MODES[int(m)] for m in self.mode[:, self.touch_joint]]

    def series(self) -> Dict[str, np.ndarray]:
        """All time series by name."""
        names = ("time",) + JOINT_SERIES + SCALAR_SERIES
        return {n: getattr(self, n) for n in names}

    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` indexed by time (s); per-joint series become one column per
        joint named ``"<series>.<joint>"``, e.g. ``"true_external_torque.joint3"``.
        Needs pandas (``pip install softtouch[pandas]``)."""
        try:
            import pandas as pd  # type: ignore[import-untyped,unused-ignore]
        except ImportError as e:  # pragma: no cover - exercised only without pandas
            raise ImportError("to_pandas() needs pandas: pip install pandas") from e
        cols: Dict[str, np.ndarray] = {}
        for n in JOINT_SERIES:
            a = getattr(self, n)
            for j, jn in enumerate(self.joint_names):
                cols[f"{n}.{jn}"] = a[:, j]
        for n in SCALAR_SERIES:
            cols[n] = getattr(self, n)
        return pd.DataFrame(cols, index=pd.Index(self.time, name="time"))


def run_config(config: ConfigLike) -> Result:
    """Runs one scenario config (see :func:`load_config`). A top-level, picklable function:
    this is what :func:`sweep` submits to an executor."""
    return Result._from_raw(_softtouch.run(load_config(config)))


def simulate(
    env: Optional[str] = None,
    method: Optional[str] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    config: Optional[ConfigLike] = None,
) -> Result:
    """Runs the paper's experiment on the simulated arm and returns a :class:`Result`.

    Without ``config``: environment ``env`` (default ``"concrete"``; also ``"styrofoam"``,
    ``"cardboard"``, ``"none"``, ``"custom"``), method ``method`` (default ``"adaptive"``,
    the adaptive contact loop; the paper's are ``"position"``, ``"hybrid"``, ``"init"``,
    ``"brake"`` and ``"proposed"``), ``duration`` s (default
    10) and noise ``seed`` (default 0). With ``config`` (dict, TOML string or path), the
    config is the base and any of ``env``, ``method``, ``duration``, ``seed`` given
    overrides it. Bad names or values raise ``ValueError``, as does a run whose result
    would exceed ``MAX_RESULT_BYTES`` (2 GiB of arrays: 368 bytes per control period, so
    about 5.8 million periods; the message gives the size). The simulation runs on a Rust
    thread with the GIL released; Ctrl-C stops it within a control period (at most 10,000
    physics steps, tens of ms) and raises ``KeyboardInterrupt``.
    """
    if env is not None or method is not None:
        # Checks the names first, for the simulator's precise message.
        _softtouch.paper_config(env or "concrete", method or "adaptive")
    base: Dict[str, Any] = (
        _softtouch.config_to_dict(load_config(config)) if config is not None else {}
    )
    for key, value in (("env", env), ("method", method), ("duration", duration), ("seed", seed)):
        if value is not None:
            base[key] = value
    return run_config(base)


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
