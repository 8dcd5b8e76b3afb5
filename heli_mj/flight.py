"""Flight records: what a rollout of any policy through a `helicopter` environment leaves behind."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import aero
from aero.state import POSITION_NED
from heli_mj.rules import CONTROL_TIMESTEP_S


@dataclass
class FlightRecord:
    """One episode, sampled at the control step.

    n control steps give n + 1 sampled states: state k is at time_s[k]; controls[k] (the applied U, rad)
    act from time_s[k] to time_s[k + 1] and earn reward[k].

    Attributes:
        task: task name.
        start_ned: the start offset from the set-point (3,) [m].
        time_s: (n + 1,) [s].
        state: (n + 1, 16) docs/MODEL.md states (u v w p q r phi theta psi x y z a b c d), NED/FRD, SI.
        setpoint_ned: (n + 1, 3) the set-point (moving for `track`) [m].
        wind_ned: (n + 1, 3) [m/s].
        controls: (n, 4) applied U = (d_col, d_lat, d_lon, d_ped) [rad].
        actions: (n, k) the raw actions the policy returned.
        reward: (n,).
        reward_terms: name -> (n,) each term of the reward; they sum to `reward` (multiply, for "tolerance").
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
    control_step_s: float = CONTROL_TIMESTEP_S  # [s]
    trim_controls: np.ndarray = field(default_factory=lambda: np.zeros(4))

    @property
    def position_error_ned(self) -> np.ndarray:
        """(n + 1, 3) position minus set-point [m]."""
        return self.state[:, POSITION_NED] - self.setpoint_ned

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


AERO_FIELDS = ("thrust_n", "torque_nm", "tail_thrust_n", "induced_velocity_mps", "tail_induced_velocity_mps")
"""The rotor quantities a FlightRecord keeps per sample."""

Policy = Callable[[dict], np.ndarray]
"""What flies a helicopter (a controller's `act`): the observation dict (name -> (k,), or (N, k) for a
batch) in, the action (a,) or the actions (N, a) out."""


def fly(env, policy: Policy, max_steps: int | None = None) -> FlightRecord:
    """Run one episode of a `helicopter` environment under policy and record it.

    Args:
        env: a dm_control environment of the `helicopter` domain (not yet reset, or at any point).
        policy: called with each step's observation dict; returns an action for env.action_spec().
        max_steps: stop after this many control steps even if the episode goes on.

    Returns:
        The FlightRecord of the episode (reset included).
    """
    physics, task = env.physics, env.task
    ts = env.reset()
    times, states, setpoints, winds, aero_rows = [], [], [], [], []
    controls, actions, rewards, terms = [], [], [], []

    def sample() -> None:
        times.append(physics.data.time)
        states.append(physics.state())
        setpoints.append(task.setpoint_ned(physics))
        winds.append(physics.wind_ned())
        out = physics.aero_outputs()
        aero_rows.append([float(getattr(out, f)) for f in AERO_FIELDS])

    sample()
    while not ts.last() and (max_steps is None or len(actions) < max_steps):
        action = np.asarray(policy(ts.observation), dtype=float)
        ts = env.step(action)
        actions.append(action)
        controls.append(physics.controls())
        rewards.append(ts.reward)
        terms.append(dict(task.reward_terms))
        sample()
    n_act = env.action_spec().shape[0]
    aero_arr = np.array(aero_rows)
    return FlightRecord(
        task=task.name,
        start_ned=np.asarray(task.start_ned, dtype=float).copy(),
        time_s=np.array(times) - times[0],
        state=np.array(states),
        setpoint_ned=np.array(setpoints),
        wind_ned=np.array(winds),
        controls=np.array(controls).reshape(-1, 4),
        actions=np.array(actions).reshape(-1, n_act),
        reward=np.array(rewards, dtype=float),
        reward_terms={k: np.array([t[k] for t in terms]) for k in (terms[0] if terms else {})},
        aero={f: aero_arr[:, i] for i, f in enumerate(AERO_FIELDS)},
        crashed=bool(ts.last() and ts.discount == 0.0),
        control_step_s=float(env.control_timestep()),
        trim_controls=np.asarray(task.u_trim, dtype=float).copy(),
    )


def fly_batched(benv, act: Policy, max_steps: int | None = None) -> list[FlightRecord]:
    """Run one episode in each env of a `heli_mj.batched_env.BatchedEnvironment` under act and record them.

    Each env's record ends where its episode ends (a crash or the time limit), exactly as `fly` records the
    single environment of the same seed; an env whose episode is over flies on with action zero, unrecorded,
    until the last one ends.

    Returns:
        One FlightRecord per env, in env order.
    """
    n = benv.n
    obs = benv.reset()
    times, states, setpoints, winds, controls = [], [], [], [], []
    actions, rewards, terms = [], [], []
    steps = np.zeros(n, dtype=int)
    active = np.ones(n, dtype=bool)
    crashed = np.zeros(n, dtype=bool)

    def sample() -> None:
        times.append(benv.time_s.copy())
        states.append(benv.state())
        setpoints.append(benv.setpoint_ned())
        winds.append(benv.physics.wind_ned())
        controls.append(benv.controls())

    sample()
    while active.any() and (max_steps is None or len(actions) < max_steps):
        action = np.array(act(obs), dtype=float).reshape(n, benv.action_size)
        action[~active] = 0.0
        out = benv.step(action)
        actions.append(action)
        rewards.append(out.reward)
        terms.append(out.reward_terms)
        sample()
        steps[active] += 1
        crashed |= active & out.terminated
        active &= ~(out.terminated | out.truncated)
        obs = out.observation
    records = []
    for i in range(n):
        k = int(steps[i])
        state = np.array([s[i] for s in states[: k + 1]])
        control_samples = np.array([c[i] for c in controls[: k + 1]])
        wind = np.array([w[i] for w in winds[: k + 1]])
        airframe = benv.episode_airframes[i]  # the helicopter's own (None: the task's nominal one)
        out = aero.aero_outputs(
            state, control_samples, wind, benv.definition.params if airframe is None else airframe
        )
        records.append(
            FlightRecord(
                task=benv.task,
                start_ned=benv.start_ned[i].copy(),
                time_s=np.array([t[i] for t in times[: k + 1]]) - times[0][i],
                state=state,
                setpoint_ned=np.array([p[i] for p in setpoints[: k + 1]]),
                wind_ned=wind,
                controls=control_samples[1:].reshape(-1, 4),
                actions=np.array([a[i] for a in actions[:k]]).reshape(-1, benv.action_size),
                reward=np.array([r[i] for r in rewards[:k]], dtype=float),
                reward_terms={
                    name: np.array([t[name][i] for t in terms[:k]]) for name in (terms[0] if k else {})
                },
                aero={f: np.asarray(getattr(out, f), dtype=float).reshape(k + 1) for f in AERO_FIELDS},
                crashed=bool(crashed[i]),
                control_step_s=float(benv.control_timestep_s),
                trim_controls=np.asarray(benv.u_trim, dtype=float).copy(),
            )
        )
    return records
