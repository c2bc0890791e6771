"""smqt — aerial tool operation with quadrotors as rotating thrust generators.

Python API of the smqt Rust toolkit (H. Nguyen, S. Park, D. Lee, "Aerial Tool Operation System
using Quadrotors as Rotating Thrust Generators", IROS 2015; equation numbers are the paper's).

Conventions (every function and class):

- SI units: m, kg, s, N, N·m, rad.
- World frame {O}: North-East-Down; gravity is +g e₃.
- Tool frame {T}: N-E-D axes at the tool's centre of mass. Quadrotor bodies: forward-right-down.
- Rotations are body → world (R₀); give them as a (3, 3) matrix or a unit quaternion
  [w, x, y, z]. Angular velocities are in the body's own frame (ω₀ in {T}).
- Thrusts Γᵢ = λᵢ R₀ᵀ Rᵢ e₃ are in the tool frame; a hovering quadrotor has Γᵢ ∥ +e₃ (down).
- Wrenches [F; M] are in the tool frame, moments about the tool's centre of mass.
- Arrays in and out are float64 numpy arrays; a wrong shape, a wrong type or a NaN raises
  :class:`InputError` naming the argument.

Quick start::

    import numpy as np, smqt
    model = smqt.Model.preset("s3qt")
    hover = np.array([0.0, 0.0, model.mass_total * model.g])
    a = smqt.allocate(model, hover, np.zeros(3))          # SOCP (6)-(7)
    print(a.status, a.gammas)                             # "optimal", (3, 3) thrusts (N)
    r = smqt.run("s2qt-rectangle")                        # the paper's Fig. 5 scenario
    print(r.metrics["tip_rms"], r.tip_position.shape)
"""

from __future__ import annotations

import os as _os
from typing import Any, Mapping, Optional, Union

import numpy as _np

from . import _native
from ._native import (
    Actuation,
    AllocationResult,
    Allocator,
    ConfigError,
    Diagnostics,
    InfeasibleError,
    InputError,
    Model,
    Reference,
    S2qtController,
    S3qtController,
    SimulationError,
    SmqtError,
    ToolState,
    allocate,
    scenario_dict,
    scenario_toml,
    scenarios,
)
from . import design
from ._results import RunResult
from .sweep import sweep

__version__: str = _native.__version__

__all__ = [
    "Actuation",
    "AllocationResult",
    "Allocator",
    "ConfigError",
    "Diagnostics",
    "InfeasibleError",
    "InputError",
    "Model",
    "Reference",
    "RunResult",
    "S2qtController",
    "S3qtController",
    "Simulation",
    "SimulationError",
    "SmqtError",
    "ToolState",
    "allocate",
    "design",
    "run",
    "scenario_dict",
    "scenario_toml",
    "scenarios",
    "sweep",
    "quat_to_matrix",
    "rotation_from_rpy",
    "__version__",
]

ScenarioLike = Union[str, "_os.PathLike[str]", Mapping[str, Any]]


def run(
    scenario: ScenarioLike,
    log: Optional[Union[str, "_os.PathLike[str]"]] = None,
    *,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
) -> RunResult:
    """Run a closed-loop scenario and return its recorded signals and metrics.

    Parameters
    ----------
    scenario
        A scenario file path (TOML, the format of ``smqt run FILE``), a built-in name (see
        :func:`scenarios`, e.g. ``"s2qt-rectangle"``), or a dict with the scenario file's keys
        (start from :func:`scenario_dict`).
    log
        Write an MCAP log here (the same Foxglove-ready log as ``smqt run -o LOG.mcap``).
    duration
        Override the scenario's simulated duration (s).
    seed
        Override the scenario's random seed (sensor noise).

    Returns
    -------
    RunResult
        numpy arrays over the recorded control ticks (``t``, ``tool_position``,
        ``tool_quaternion``, ``tip_position``, ``tip_reference``, ``gammas``, ``swing``,
        ``rotor_thrusts``, …), ``metrics`` (smqt-sim's Metrics) and ``summary`` (the keys and
        numbers of ``smqt run --json``).

    The GIL is released while the simulation runs; Ctrl-C stops it (the log is finished) and
    raises KeyboardInterrupt. Raises :class:`ConfigError` for an invalid scenario and
    :class:`SimulationError` when the run fails (divergence, log I/O).
    """
    raw = _native.run_raw(scenario, log, duration, seed)
    return RunResult(raw)


class Simulation(_native.Simulation):
    """A scenario's closed loop stepped one control tick at a time (bring your own controller).

    ``Simulation(scenario)`` takes a path, a built-in name or a dict (as :func:`run`).
    ``step()`` runs the scenario's own controller; ``step(wrench=w)`` allocates your wrench
    [F_d; M_d] (tool frame; N, N·m; shape (6,)) with the scenario's allocator;
    ``step(gammas=g)`` applies your thrusts Γᵢ (tool frame, N; shape (N, 3)). Each step advances
    ``dt`` = 1 / rates.control seconds (physics, attitude control, sensors and disturbances run
    inside). Read ``state`` (measured tool state), ``true_state``, ``reference()``, ``t``;
    ``result()`` returns a :class:`RunResult` of the ticks so far.

    Each step is the same closed-loop period that :func:`run` loops over: ``step()`` repeated
    gives :func:`run`'s frames bit for bit (recorded every ``rates.log_decimation``-th tick), and
    the scenario's divergence bounds (``plant.max_tip_error``, ``plant.max_tilt_deg``) raise the
    same :class:`SimulationError` at the same time; after that every step raises. With
    ``gammas=`` no allocation runs: the tick's ``alloc_status`` is ``"error"``, its residual zero
    and its ``wrench_desired`` is B Γ. Unlike :func:`run`, stepping may go past ``duration``.
    """

    def result(self) -> RunResult:
        """The recorded ticks so far, as a :class:`RunResult`."""
        return RunResult(self.result_raw())


def quat_to_matrix(q: Any) -> _np.ndarray:
    """Rotation matrix(es) of unit quaternion(s) ``[w, x, y, z]`` (Hamilton, body → world).

    ``q`` has shape (..., 4); the result has shape (..., 3, 3).
    """
    q = _np.asarray(q, dtype=_np.float64)
    if q.shape[-1:] != (4,):
        raise InputError(f"q: expected shape (..., 4), got {q.shape}")
    q = q / _np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = _np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> _np.ndarray:
    """R = R_z(yaw) R_y(pitch) R_x(roll) (rad; tool → world, NED), shape (3, 3).

    The Z-Y-X convention of the scenario files' ``attitude_deg`` keys (which are in degrees).
    """
    cr, sr = _np.cos(roll), _np.sin(roll)
    cp, sp = _np.cos(pitch), _np.sin(pitch)
    cy, sy = _np.cos(yaw), _np.sin(yaw)
    rz = _np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = _np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = _np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx
