"""Stubs of the Rust extension ``softtouch._softtouch`` (hand-written; checked by
``python -m mypy.stubtest softtouch._softtouch`` in the tests)."""

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "BUNDLED_URDF",
    "BUNDLED_DRIVE",
    "TOUCH_JOINT",
    "MAX_RESULT_BYTES",
    "LIVE_ADDR",
    "RECORD_FIELDS",
    "RESULT_BYTES_PER_STEP",
    "Arm",
    "Controller",
    "config_from_dict",
    "config_from_toml",
    "config_to_dict",
    "identify",
    "paper_config",
    "run",
    "cancel_running",
    "sweep",
    "analyze_force_loop",
    "design_force_gains",
    "read_mcap",
]

__version__: str
BUNDLED_URDF: str
BUNDLED_DRIVE: str
TOUCH_JOINT: int
MAX_RESULT_BYTES: int
LIVE_ADDR: str
#: The one schema of a run's per-sample channels (``softtouch_sim::schema::fields``), in
#: order: dicts with ``name`` (str), ``per_joint`` (bool), ``dtype`` ("float64" or
#: "uint8"), ``unit`` (str), ``description`` (str), ``codes`` (Dict[int, str] or None).
RECORD_FIELDS: List[Dict[str, Any]]
RESULT_BYTES_PER_STEP: int

_ArrayLike = Union[npt.ArrayLike, Sequence[float]]
_F64 = npt.NDArray[np.float64]

@final
class Arm:
    """An arm model with the core's rigid-body link dynamics (3 joints)."""

    #: A batched call of at least this many states is shared with one helper thread per
    #: further core (the calling thread works too, with the GIL released); smaller
    #: batches run on the calling thread alone.
    PARALLEL_MIN_ROWS: int

    @staticmethod
    def default() -> Arm: ...
    @staticmethod
    def from_urdf(
        path: Union[str, os.PathLike[str]], drive_path: Optional[Union[str, os.PathLike[str]]] = None
    ) -> Arm: ...
    @staticmethod
    def _from_strs(urdf: str, urdf_name: str, drive: str, drive_name: str) -> Arm: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, str, str, str]]: ...
    @property
    def name(self) -> str: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def drives(self) -> List[Dict[str, float]]: ...
    # Each dynamics call takes one state (shape (3,)) or a batch of N states (shape
    # (N, 3), every argument alike), and returns shape (3,) / (N, 3) ((3, 3) / (N, 3, 3)
    # for the mass matrix). With ``out`` (float64, C-contiguous, writeable, exactly that
    # shape) the result is written into it and ``out`` is returned.
    def mass_matrix(self, q: _ArrayLike, *, out: Optional[_F64] = None) -> _F64: ...
    def gravity(self, q: _ArrayLike, *, out: Optional[_F64] = None) -> _F64: ...
    def bias(self, q: _ArrayLike, qd: _ArrayLike, *, out: Optional[_F64] = None) -> _F64: ...
    def inverse_dynamics(
        self, q: _ArrayLike, qd: _ArrayLike, qdd: _ArrayLike, *, out: Optional[_F64] = None
    ) -> _F64: ...

@final
class Controller:
    """The core controller, stepped one sample at a time."""

    def __new__(
        cls,
        arm: Optional[Arm] = None,
        *,
        config: Union[Dict[str, Any], str, "os.PathLike[str]", None] = None,
        **fields: Any,
    ) -> Controller:
        """The core's ControllerConfig field for field: ``config`` (a dict, or a TOML file's
        ``[controller]`` table) and then ``fields`` over the core's defaults (see
        ``Controller.default_config()``)."""
    @staticmethod
    def single_joint(
        drive: Optional[Dict[str, float]] = None,
        *,
        inertia: Optional[float] = None,
        load_torque: float = 0.0,
        coulomb: float = 0.0,
        coulomb_speed: float = 0.01,
        config: Union[Dict[str, Any], str, "os.PathLike[str]", None] = None,
        **fields: Any,
    ) -> Controller: ...
    def config(self) -> Dict[str, Any]: ...
    def config_toml(self) -> str: ...
    @staticmethod
    def default_config() -> Dict[str, Any]: ...
    @staticmethod
    def example_drive() -> Dict[str, float]: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def modes(self) -> List[str]: ...
    @property
    def fault(self) -> Optional[str]: ...
    def reset(self, motor_angle: _ArrayLike) -> None: ...
    def step(
        self,
        motor_angle: _ArrayLike,
        current: _ArrayLike,
        ref_position: _ArrayLike,
        ref_velocity: Optional[_ArrayLike] = None,
    ) -> Tuple[_F64, Dict[str, Any]]: ...
    def step_current(
        self,
        motor_angle: _ArrayLike,
        current: _ArrayLike,
        ref_position: _ArrayLike,
        ref_velocity: Optional[_ArrayLike] = None,
    ) -> _F64: ...

def config_from_dict(d: Dict[str, Any]) -> str: ...
def config_from_toml(text: str, name: str = "config") -> str: ...
def config_to_dict(text: str) -> Dict[str, Any]: ...
def paper_config(env: str = "concrete", method: str = "adaptive") -> str: ...
def run(
    config: str,
    model: Optional[str] = None,
    live: Optional[str] = None,
    live_speed: float = 1.0,
) -> Dict[str, Any]: ...
def identify(
    mode: str = "links",
    model_error: Optional[Dict[str, float]] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    amplitude: Optional[Sequence[float]] = None,
    centre: Optional[Sequence[float]] = None,
) -> str: ...
def cancel_running() -> None: ...
def sweep(
    configs: Sequence[str],
    workers: Optional[int] = None,
    progress: Optional[Callable[[], Any]] = None,
) -> List[Dict[str, Any]]: ...
def analyze_force_loop(
    k_en: float,
    *,
    gains: Optional[Dict[str, float]] = None,
    side: str = "motor",
    gear_ratio: float = 100.0,
    speed_bandwidth: float = 100.0,
) -> Dict[str, Any]: ...
def design_force_gains(
    k_en: float,
    settling_time: float,
    damping: float,
    *,
    side: str = "motor",
    gear_ratio: float = 100.0,
    speed_bandwidth: float = 100.0,
    min_speed_margin: float = 3.0,
    k_fsp1: float = 0.5,
    k_fsd1: float = 0.005,
) -> Dict[str, float]: ...
def read_mcap(path: str) -> Dict[str, Any]: ...
