"""Flight records: what a rollout of any policy through a `helicopter` environment leaves behind."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class FlightRecord:
    """One episode, sampled at the control step.

    n control steps give n + 1 sampled states: state k is at time_s[k]; controls[k] (the applied U, rad)
    act from time_s[k] to time_s[k + 1] and earn reward[k].

    Attributes:
        task: task name.
        start_ned: the start offset from the set-point (3,) [m].
        time_s: (n + 1,) [s].
        state: (n + 1, 16) MODEL.md states (u v w p q r phi theta psi x y z a b c d), NED/FRD, SI.
        setpoint_ned: (n + 1, 3) the set-point (moving for `track`) [m].
        wind_ned: (n + 1, 3) [m/s].
        controls: (n, 4) applied U = (d_col, d_lat, d_lon, d_ped) [rad].
        actions: (n, k) the raw actions the policy returned.
        reward: (n,).
        reward_terms: name -> (n,) each term of the reward; they sum to `reward`.
        aero: name -> (n + 1,) rotor quantities (thrust_n, torque_nm, tail_thrust_n, induced_velocity_mps,
            tail_induced_velocity_mps).
        crashed: the episode ended by a crash (discount 0) rather than the time limit.
        control_step_s: the control step [s].
        trim_controls: (4,) the hover trim U [rad].
    """

    task: str
    start_ned: np.ndarray
    time_s: np.ndarray
    state: np.ndarray
    setpoint_ned: np.ndarray
    wind_ned: np.ndarray
    controls: np.ndarray
    actions: np.ndarray
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray] = field(default_factory=dict)
    aero: dict[str, np.ndarray] = field(default_factory=dict)
    crashed: bool = False
    control_step_s: float = 0.03
    trim_controls: np.ndarray = field(default_factory=lambda: np.zeros(4))

    @property
    def position_error_ned(self) -> np.ndarray:
        """(n + 1, 3) position minus set-point [m]."""
        return self.state[:, 9:12] - self.setpoint_ned

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


Policy = Callable[[object], np.ndarray]
"""A controller: takes a dm_env TimeStep, returns an action for the environment's action spec."""
