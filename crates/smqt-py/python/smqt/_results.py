"""The result of :func:`smqt.run` and :meth:`smqt.Simulation.result` (pure Python)."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import numpy as np

# name -> (shape description, unit and frame); K = recorded ticks, N = quadrotors
SIGNALS: Dict[str, Tuple[str, str]] = {
    "t": ("(K,)", "time (s)"),
    "tool_position": ("(K, 3)", "tool centre of mass x₀, world NED (m)"),
    "tool_velocity": ("(K, 3)", "ẋ₀, world (m/s)"),
    "tool_quaternion": ("(K, 4)", "R₀ as [w, x, y, z], tool → world"),
    "tool_omega": ("(K, 3)", "ω₀, tool frame (rad/s)"),
    "tool_position_measured": ("(K, 3)", "x₀ as measured (motion capture), world (m)"),
    "tool_quaternion_measured": ("(K, 4)", "R₀ as measured, [w, x, y, z]"),
    "tip_position": ("(K, 3)", "tool tip y = x₀ + R₀ d, world (m)"),
    "tip_velocity": ("(K, 3)", "ẏ, world (m/s)"),
    "tip_reference": ("(K, 3)", "y_d, world (m)"),
    "tip_reference_velocity": ("(K, 3)", "ẏ_d, world (m/s)"),
    "reference_quaternion": ("(K, 4)", "R_d as [w, x, y, z]"),
    "tip_error": ("(K, 3)", "y − y_d, world (m)"),
    "attitude_error_angle": ("(K,)", "attitude (S3QT) or pointing (S2QT) error (rad)"),
    "attitude_error": ("(K, 3)", "controller attitude error, tool frame"),
    "velocity_error": ("(K, 3)", "ẋ₀ − ẋ_d, world (m/s)"),
    "wrench_desired": ("(K, 6)", "[F_d; M_d], tool frame (N, N·m)"),
    "wrench_residual": ("(K, 6)", "BΓ − [F_d; M_d], tool frame (N, N·m)"),
    "alloc_status": ("(K,)", "allocation status (str)"),
    "alloc_iterations": ("(K,)", "allocator iterations"),
    "solve_time": ("(K,)", "allocation wall time (s)"),
    "lyapunov": ("(K,)", "Lyapunov value V of the tool law"),
    "tip_force": ("(K, 3)", "external force at the tip (applied + contact), world (N)"),
    "tip_force_measured": ("(K, 3)", "measured tip force when fed forward, world (N)"),
    "wind": ("(K, 3)", "wind velocity, world (m/s)"),
    # runs with [controller.robust] only (docs/ROBUST.md)
    "robust_horizon": ("(K,)", "robust layer: prediction horizon t + τ_a − t_m (s)"),
    "robust_predicted_tip": ("(K, 3)", "robust layer: the tip of the state the law was given, world (m)"),
    "robust_force_estimate": ("(K, 3)", "robust layer: estimated external force, world (N)"),
    "robust_torque_estimate": ("(K, 3)", "robust layer: estimated external torque, tool frame (N·m)"),
    "robust_force_compensated": ("(K, 3)", "robust layer: the compensated (clipped) force, world (N)"),
    "robust_torque_compensated": ("(K, 3)", "robust layer: the compensated torque, tool frame (N·m)"),
    "robust_unactuated_moment": ("(K,)", "robust layer, S2QT: estimated moment about the joint line (N·m)"),
    "gammas": ("(K, N, 3)", "commanded thrusts Γᵢ, tool frame (N)"),
    "swing": ("(K, N)", "joint swing: angle of R₀ᵀRᵢe₃ from pᵢ (rad)"),
    "cone_margin": ("(K, N)", "φᵢ − swing (rad); < 0 = outside the joint range"),
    "gamma_cone_margin": ("(K, N)", "φᵢ − angle(Γᵢ, pᵢ) of the command (rad)"),
    "thrust": ("(K, N)", "achieved total thrust λᵢ (N)"),
    "thrust_command": ("(K, N)", "commanded total thrust (N)"),
    "rotor_thrusts": ("(K, N, 4)", "achieved rotor thrusts (N)"),
    "rotor_commands": ("(K, N, 4)", "commanded rotor thrusts (N)"),
    "quad_position": ("(K, N, 3)", "quadrotor centres (= joints), world (m)"),
    "quad_velocity": ("(K, N, 3)", "quadrotor velocities, world (m/s)"),
    "quad_quaternion": ("(K, N, 4)", "Rᵢ as [w, x, y, z], body → world"),
    "quad_omega": ("(K, N, 3)", "ωᵢ, body frame FRD (rad/s)"),
    "thrust_axis": ("(K, N, 3)", "R₀ᵀRᵢe₃, tool frame"),
    "torque_command": ("(K, N, 3)", "commanded body torques τᵢ, body frame (N·m)"),
}


class RunResult:
    """Recorded signals of a run as numpy float64 arrays, plus ``metrics`` and the outcome.

    Every signal of :data:`SIGNALS` is an attribute (``r.tip_position``) and an item
    (``r["tip_position"]``). Metrics (``r.metrics``) are a dict with the keys of smqt-sim's
    ``Metrics`` — the same numbers ``smqt run --json`` prints: tip_rms, tip_max, tip_final (m),
    attitude_rms/max/final (rad), swing_max, cone_margin_min (rad), infeasible_ticks, … (frames
    with t ≥ the scenario's ``pass.after``). ``r.summary`` is the end-of-run summary with the keys
    and numbers of ``smqt run --json`` (tip_error_rms, tip_error_max, tip_error_rms_settled,
    attitude_error_rms, max_swing, min_cone_margin, infeasible_ticks, …).
    """

    t: np.ndarray
    tool_position: np.ndarray
    tool_velocity: np.ndarray
    tool_quaternion: np.ndarray
    tool_omega: np.ndarray
    tip_position: np.ndarray
    tip_reference: np.ndarray
    tip_error: np.ndarray
    attitude_error_angle: np.ndarray
    wrench_desired: np.ndarray
    wrench_residual: np.ndarray
    alloc_status: np.ndarray
    gammas: np.ndarray
    swing: np.ndarray
    cone_margin: np.ndarray
    thrust: np.ndarray
    rotor_thrusts: np.ndarray
    metrics: Dict[str, Any]
    summary: Dict[str, Any]
    outcome: str
    simulated_time: float
    tool_ticks: int
    passed: bool
    pass_failures: Optional[List[str]]
    name: str
    n: int

    def __init__(self, raw: Dict[str, Any]) -> None:
        self._raw = dict(raw)
        status = self._raw.get("alloc_status")
        if isinstance(status, list):
            self._raw["alloc_status"] = np.array(status, dtype=str)
        for key, value in self._raw.items():
            setattr(self, key, value)

    def __getitem__(self, key: str) -> Any:
        return self._raw[key]

    def __contains__(self, key: object) -> bool:
        return key in self._raw

    def keys(self) -> List[str]:
        """Names of every field."""
        return list(self._raw)

    @property
    def signals(self) -> Dict[str, np.ndarray]:
        """The array signals only (name → array)."""
        return {k: v for k, v in self._raw.items() if isinstance(v, np.ndarray)}

    @property
    def tip_error_norm(self) -> np.ndarray:
        """|y − y_d| per tick (m), shape (K,)."""
        return np.linalg.norm(self.tip_error, axis=1)

    def __len__(self) -> int:
        return int(len(self._raw.get("t", ())))

    def __repr__(self) -> str:
        m = self._raw.get("metrics") or {}
        return (
            f"RunResult(name={self._raw.get('name')!r}, n={self._raw.get('n')}, ticks={len(self)}, "
            f"outcome={self._raw.get('outcome')!r}, tip_rms={m.get('tip_rms', float('nan')):.4f} m)"
        )
