"""Type stubs of smqt._native (the compiled module). Units and frames: see the smqt package doc."""

from os import PathLike
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
Rotation = ArrayLike  # (3, 3) rotation matrix or (4,) quaternion [w, x, y, z]
ScenarioLike = Union[str, PathLike[str], Mapping[str, Any]]
Method = Literal["realtime", "clarabel", "closed-form"]
Status = Literal["optimal", "best_effort", "max_iterations", "error"]

class SmqtError(Exception): ...
class ConfigError(SmqtError, ValueError): ...
class InputError(SmqtError, ValueError): ...
class InfeasibleError(SmqtError): ...
class SimulationError(SmqtError, RuntimeError): ...

class Actuation:
    """Prop. 1: rank of B(r), and for rank 5 the missing wrench direction and the joint line."""

    rank: int
    fully_actuated: bool
    missing_direction: Optional[Array]
    joint_line: Optional[Tuple[Array, Array]]

class Model:
    """A validated SmQT model of N quadrotors, 2 ≤ N ≤ 8 (SI units, NED, tool frame at CoM)."""

    @staticmethod
    def preset(name: Literal["s2qt-prototype", "s2qt-ideal", "s3qt"]) -> Model: ...
    @staticmethod
    def presets() -> Dict[str, str]: ...
    @staticmethod
    def from_toml(path: Union[str, PathLike[str]]) -> Model: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Model: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def n(self) -> int: ...
    @property
    def mass_total(self) -> float:
        """Total mass of tool and quadrotors (kg)."""
    @property
    def g(self) -> float:
        """Gravity (m/s²)."""
    @property
    def tip(self) -> Array:
        """Tool-tip offset d, tool frame (m), (3,)."""
    @property
    def attachment_points(self) -> Array:
        """rᵢ, tool frame (m), (N, 3)."""
    @property
    def cone_axes(self) -> Array:
        """Unit pᵢ, tool frame, (N, 3)."""
    @property
    def cone_half_angles(self) -> Array:
        """φᵢ (rad), (N,)."""
    @property
    def thrust_max(self) -> Array:
        """λ_max,i = 4 f_max (N), (N,)."""
    @property
    def inertia_bar(self) -> Array:
        """J̄ = J₀ − Σ mᵢ S(rᵢ)² (kg·m²), (3, 3)."""
    def mass_matrix(self, r0: Rotation) -> Array:
        """M(R₀) of eq. (4), (6, 6)."""
    def coriolis(self, r0: Rotation, omega0: ArrayLike) -> Array:
        """C(R₀, ω₀) of eq. (4), (6,)."""
    def gravity(self, r0: Rotation) -> Array:
        """G(R₀) of eq. (4), (6,)."""
    def input_matrix(self) -> Array:
        """B(r), (6, 3N): BΓ = [ΣΓᵢ; Σ rᵢ×Γᵢ] with Γ = gammas.reshape(-1)."""
    def wrench_of(self, gammas: ArrayLike) -> Array:
        """[F; M] (tool frame) of thrusts (N, 3), (6,)."""
    def forward_dynamics(
        self,
        R0: Rotation,
        omega0: ArrayLike,
        gammas: ArrayLike,
        f_ext: Optional[ArrayLike] = None,
        tau_ext: Optional[ArrayLike] = None,
    ) -> Array:
        """ξ̇ = [ẍ₀ (world, m/s²); ω̇₀ (tool, rad/s²)] of eq. (4), (6,)."""
    def actuation(self) -> Actuation: ...
    def force_closure(self) -> Dict[str, Any]: ...
    def capability(self, max_tilt: Optional[float] = None, tilt_steps: int = 31) -> Dict[str, Any]: ...
    def max_load(self, R0: Rotation, direction: ArrayLike) -> Optional[float]: ...

class AllocationResult:
    gammas: Array
    """Γᵢ, tool frame (N), (N, 3)."""
    status: Status
    residual: Array
    """BΓ − [F_d; M_d] (N, N·m), (6,)."""
    iterations: int
    objective: float
    dual_bound: Optional[float]
    method: Method
    message: Optional[str]
    @property
    def feasible(self) -> bool: ...
    @property
    def thrusts(self) -> Array:
        """|Γᵢ| (N), (N,)."""

def allocate(
    model: Model,
    force: ArrayLike,
    moment: ArrayLike,
    method: Method = "realtime",
    thrust_max: Optional[Union[float, ArrayLike]] = None,
    weights: Optional[ArrayLike] = None,
    strict: bool = False,
) -> AllocationResult:
    """Solve the allocation SOCP (6)-(7) for [F_d; M_d] (tool frame; N, N·m)."""

class Allocator:
    def __init__(
        self,
        model: Model,
        method: Method = "realtime",
        thrust_max: Optional[Union[float, ArrayLike]] = None,
        weights: Optional[ArrayLike] = None,
    ) -> None: ...
    def allocate(self, force: ArrayLike, moment: ArrayLike, strict: bool = False) -> AllocationResult: ...
    def reset(self) -> None: ...
    @property
    def method(self) -> Method: ...
    @property
    def n(self) -> int: ...

class ToolState:
    def __init__(
        self,
        position: Optional[ArrayLike] = None,
        velocity: Optional[ArrayLike] = None,
        attitude: Optional[Rotation] = None,
        omega: Optional[ArrayLike] = None,
    ) -> None: ...
    @property
    def position(self) -> Array: ...
    @property
    def velocity(self) -> Array: ...
    @property
    def attitude(self) -> Array: ...
    @property
    def quaternion(self) -> Array: ...
    @property
    def omega(self) -> Array: ...
    def tip_position(self, d: ArrayLike) -> Array: ...

class Reference:
    def __init__(
        self,
        tip_position: ArrayLike,
        tip_velocity: Optional[ArrayLike] = None,
        tip_acceleration: Optional[ArrayLike] = None,
        attitude: Optional[Rotation] = None,
        omega: Optional[ArrayLike] = None,
        omega_dot: Optional[ArrayLike] = None,
        pointing: Optional[ArrayLike] = None,
    ) -> None: ...
    @property
    def tip_position(self) -> Array: ...
    @property
    def tip_velocity(self) -> Array: ...
    @property
    def tip_acceleration(self) -> Array: ...
    @property
    def attitude(self) -> Array: ...
    @property
    def omega(self) -> Array: ...
    @property
    def omega_dot(self) -> Array: ...
    @property
    def pointing(self) -> Array: ...

class Diagnostics:
    tip_error: Array
    velocity_error: Array
    attitude_error: Array
    attitude_error_angle: float
    omega_error: Array
    lyapunov: float
    unactuated_removed: float
    def to_dict(self) -> Dict[str, Any]: ...

StateLike = Union[ToolState, Mapping[str, Any]]
ReferenceLike = Union[Reference, Mapping[str, Any]]

class S2qtController:
    def __init__(self, model: Model, gains: Optional[Mapping[str, float]] = None) -> None: ...
    @staticmethod
    def default_gains() -> Dict[str, float]: ...
    @property
    def gains(self) -> Dict[str, float]: ...
    @property
    def pointing_axis(self) -> Array: ...
    def update(
        self, state: StateLike, reference: ReferenceLike, tip_force: Optional[ArrayLike] = None
    ) -> Tuple[Array, Diagnostics]: ...

class S3qtController:
    def __init__(self, model: Model, gains: Optional[Mapping[str, float]] = None) -> None: ...
    @staticmethod
    def default_gains() -> Dict[str, float]: ...
    @property
    def gains(self) -> Dict[str, float]: ...
    def update(
        self, state: StateLike, reference: ReferenceLike, tip_force: Optional[ArrayLike] = None
    ) -> Tuple[Array, Diagnostics]: ...

def run_raw(
    scenario: ScenarioLike,
    log: Optional[Union[str, PathLike[str]]] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
) -> Dict[str, Any]: ...
def scenarios() -> List[str]: ...
def scenario_dict(scenario: ScenarioLike) -> Dict[str, Any]: ...
def scenario_toml(scenario: ScenarioLike) -> str: ...

class Simulation:
    def __init__(
        self, scenario: ScenarioLike, duration: Optional[float] = None, seed: Optional[int] = None
    ) -> None: ...
    def step(self, wrench: Optional[ArrayLike] = None, gammas: Optional[ArrayLike] = None) -> float: ...
    def run(self, until: Optional[float] = None) -> float: ...
    @property
    def t(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def n(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def model(self) -> Model: ...
    @property
    def state(self) -> ToolState: ...
    @property
    def true_state(self) -> ToolState: ...
    @property
    def tip_force_measured(self) -> Array: ...
    def reference(self, t: Optional[float] = None) -> Reference: ...
    @property
    def gammas(self) -> Array: ...
    def last_diagnostics(self) -> Optional[Diagnostics]: ...
    def result_raw(self) -> Dict[str, Any]: ...

class Study:
    """A checked study file (smqt_sim::study::Study); results cross as Arrow IPC stream bytes."""

    def __init__(self, path_or_text: Union[str, PathLike[str]], origin: Optional[str] = None) -> None: ...
    @property
    def n_runs(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def axes(self) -> List[str]: ...
    @property
    def metrics(self) -> List[str]: ...
    @property
    def samples(self) -> int: ...
    @property
    def batch_rows(self) -> int: ...
    def schema_ipc(self) -> bytes: ...
    def run_batch(self, indices: Sequence[int]) -> bytes: ...
    def run_all(self, workers: Optional[int] = None) -> bytes: ...
    def check_all(self) -> None: ...
    def scenario_toml(self, index: int) -> str: ...
    def write_parquet(self, ipc: Sequence[bytes], path: Union[str, PathLike[str]]) -> int: ...
    @staticmethod
    def read_parquet(path: Union[str, PathLike[str]]) -> bytes: ...

def design_optimize(source: Union[str, PathLike[str]], text: Optional[str] = None) -> Tuple[str, str]:
    """`smqt design --optimize` of a design file (or of `text`, named `source` in messages):
    (the outcome as JSON, the best design as a scenario file)."""
