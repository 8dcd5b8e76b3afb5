"""`heli airframe check`: what an airframe file makes of the model (docs/airframes.md).

`check_airframe(airframe)` trims the airframe in hover (within the actuator ranges of models/heli.xml),
computes its Lock number and flapping time constant, the open-loop modes of the hover linearisation, each
named by the states it moves most, and the closed-loop poles of the LQR designed for it;
`format_check(doc)` prints them.
"""

from __future__ import annotations

import math

import numpy as np

import aero
from aero.airframe_file import Airframe
from aero.state import STATE_NAMES
from agents.controllers import LQR_STATE_WEIGHTS, LQRController, discrete_model
from heli_mj import rules
from heli_mj.model_build import scene_model
from heli_mj.tasks import hover_trim

MODE_GROUPS = {
    "longitudinal": ("u", "q", "theta"),
    "lateral": ("v", "p", "phi"),
    "heave": ("w",),
    "yaw": ("r",),
    "flapping": ("a", "b", "c", "d"),
}
"""The states that name a mode (positions and heading left out: they ride along with every slow mode)."""
POSITIONS = {"x": "north position", "y": "east position", "z": "height", "psi": "heading"}
NEUTRAL = 1e-6
"""|eigenvalue| [1/s] below which a mode is neutral (a position or the heading, which nothing restores)."""
FAST_RADPS = 5.0
"""An oscillation faster than this [rad/s] is the fuselage swinging on its flapping rotor."""
CONTROLS = ("collective", "lateral", "longitudinal", "pedal")


class TrimError(ValueError):
    """The airframe has no hover trim, or one outside the actuator ranges: one line."""


def mode_meaning(eigenvalue: complex, vector: np.ndarray) -> str:
    """What a mode of the hover linearisation is, from its eigenvalue [1/s] and the states its eigenvector
    moves most (each state's share of |v|^2, summed per MODE_GROUPS; a neutral mode by its one state)."""
    shares = np.abs(vector) ** 2
    if abs(eigenvalue) < NEUTRAL:
        state = max(POSITIONS, key=lambda k: shares[STATE_NAMES.index(k)])
        return f"neutral: the {POSITIONS[state]} (nothing restores it)"
    group = max(MODE_GROUPS, key=lambda g: sum(shares[STATE_NAMES.index(k)] for k in MODE_GROUPS[g]))
    stable = "unstable" if eigenvalue.real > NEUTRAL else "stable"
    axis = {"longitudinal": "pitch and fore-aft speed", "lateral": "roll and side speed"}.get(group)
    if group == "flapping":
        return f"{stable} rotor and stabilizer-bar flapping"
    if axis and eigenvalue.imag != 0.0:
        if abs(eigenvalue.imag) > FAST_RADPS:
            return f"{stable} fuselage swinging on its flapping rotor ({axis})"
        return f"{stable} hover oscillation ({axis})"
    if axis:
        return f"{stable} {group} subsidence ({axis})"
    return f"{stable} {group} ({'vertical speed' if group == 'heave' else 'yaw rate'})"


def check_airframe(airframe: Airframe) -> dict:
    """The check's document: name, digest, trim, Lock number, tau_f, open-loop modes, LQR poles.

    Raises:
        TrimError: no hover trim, or a trim control outside its actuator range (one line naming it).
    """
    p = airframe.params
    try:
        x_trim, u_trim = hover_trim(p)
    except RuntimeError as e:
        raise TrimError(f"{airframe.name}: {e}") from None
    ranges = scene_model(airframe).actuator_ctrlrange
    for name, value, (low, high) in zip(CONTROLS, u_trim, ranges, strict=True):
        if not low <= value <= high:
            raise TrimError(
                f"{airframe.name}: the hover trim's {name} {value:.4f} rad is outside its range "
                f"[{low:g}, {high:g}] rad (models/heli.xml)"
            )
    a, _ = aero.linearize(x_trim, u_trim, p)
    values, vectors = np.linalg.eig(a)
    order = np.argsort(-values.real)
    modes = [
        {"eigenvalue": complex(values[i]), "meaning": mode_meaning(values[i], vectors[:, i])}
        for i in order
        if values[i].imag >= 0.0  # one of each complex pair
    ]
    return {
        "name": airframe.name,
        "digest": airframe.digest,
        "trim_controls_rad": dict(zip(CONTROLS, map(float, u_trim), strict=True)),
        "trim_roll_rad": float(x_trim[6]),
        "trim_pitch_rad": float(x_trim[7]),
        "lock_number": _lock_number(airframe),
        "flap_time_constant_s": p.flap_time_constant_s,
        "modes": modes,
        "lqr_poles": _lqr_poles(p),
    }


def _lock_number(airframe: Airframe) -> tuple[float, str]:
    """(gamma, how): from the published blade inertia where the file has one, else from tau_f."""
    p = airframe.params
    inertia = airframe.reference.get("blade_inertia_kgm2")
    if inertia:
        gamma = p.air_density_kgpm3 * p.lift_slope_per_rad * p.blade_chord_m * p.rotor_radius_m**4 / inertia
        return gamma, "rho a c R^4 / I_b, I_b from [reference] blade_inertia_kgm2"
    return 16.0 / (p.flap_time_constant_s * p.rotor_speed_radps), "16 / (tau_f Omega)"


def _lqr_poles(params: aero.HeliParams) -> list[complex]:
    """The LQR's closed-loop poles as continuous rates log(z) / dt [1/s], slowest first."""
    lqr = LQRController(rules.ACTION_SPAN_RAD.copy(), state_weights=LQR_STATE_WEIGHTS.copy(), params=params)
    ad, bd = discrete_model(params, lqr.control_step_s)
    z = np.linalg.eigvals(ad - bd @ lqr.gain)
    poles = np.log(z.astype(complex)) / lqr.control_step_s
    return [complex(s) for s in sorted(poles, key=lambda s: -s.real) if s.imag >= 0.0]


def _complex(value: complex) -> str:
    if value.imag == 0.0:
        return f"{value.real:+.3f}"
    return f"{value.real:+.3f} +- {value.imag:.3f}j"


def format_check(doc: dict) -> str:
    """The check as text: the trim, the rotor's numbers, the modes with their meaning, the LQR's poles."""
    u = doc["trim_controls_rad"]
    lock, how = doc["lock_number"]
    lines = [
        f"airframe {doc['name']} ({doc['digest']}): valid",
        "hover trim: " + ", ".join(f"{k} {v:.4f} rad" for k, v in u.items()),
        f"  attitude: roll {doc['trim_roll_rad']:.4f} rad, pitch {doc['trim_pitch_rad']:.4f} rad",
        f"Lock number {lock:.3f} ({how})",
        f"flapping time constant {doc['flap_time_constant_s']:.4f} s",
        "open-loop modes of the hover linearisation [1/s]:",
    ]
    for mode in doc["modes"]:
        lines.append(f"  {_complex(mode['eigenvalue']):>22}  {mode['meaning']}")
    slowest = doc["lqr_poles"][:6]
    lines.append("LQR closed-loop poles, slowest six [1/s] (log z / dt):")
    lines += [f"  {_complex(s):>22}" for s in slowest]
    radius = max(abs(math.e ** (s.real * rules.CONTROL_TIMESTEP_S)) for s in doc["lqr_poles"])
    lines.append(f"  spectral radius of the discrete loop {radius:.4f} (< 1: stable)")
    return "\n".join(lines)


SENSITIVITY_FIELDS = (
    "mass_kg", "ixx_kgm2", "iyy_kgm2", "izz_kgm2", "rotor_speed_radps", "rotor_radius_m", "blade_chord_m",
    "lift_slope_per_rad", "hub_stiffness_nmprad", "hub_z_m", "flap_time_constant_s", "bar_time_constant_s",
    "tail_hub_x_m", "fuselage_area_z_m2",
)  # fmt: skip
"""The parameters of docs/airframes.md's sensitivity table."""


def slowest_mode(params: aero.HeliParams) -> complex:
    """The least damped mode of the hover linearisation that is not neutral (largest real part) [1/s]."""
    x_trim, u_trim = hover_trim(params)
    values = np.linalg.eigvals(aero.linearize(x_trim, u_trim, params)[0])
    values = values[np.abs(values) > NEUTRAL]
    best = values[np.argmax(values.real + 1e-9 * np.abs(values.imag))]
    return complex(best.real, abs(best.imag))


def sensitivity(params: aero.HeliParams, fields=SENSITIVITY_FIELDS, step: float = 0.1) -> list[dict]:
    """Per field, +step (10 %) of its value: the hover collective's and pedal's change [rad] and the least
    damped mode's change [1/s], from the hover trim and linearisation (docs/airframes.md's table)."""
    import dataclasses

    _, u0 = hover_trim(params)
    mode0 = slowest_mode(params)
    rows = []
    for field in fields:
        changed = dataclasses.replace(params, **{field: getattr(params, field) * (1 + step)})
        _, u = hover_trim(changed)
        mode = slowest_mode(changed)
        rows.append({
            "field": field,
            "collective_rad": float(u[0] - u0[0]),
            "pedal_rad": float(u[3] - u0[3]),
            "mode_real_per_s": mode.real - mode0.real,
            "mode_imag_radps": mode.imag - mode0.imag,
        })  # fmt: skip
    return rows


def format_sensitivity(rows: list[dict]) -> str:
    """The sensitivity rows as docs/airframes.md's Markdown table."""
    lines = [
        "| +10 % of | hover collective | hover pedal | least damped mode: real part | its frequency |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['field']}` | {r['collective_rad']:+.4f} rad | {r['pedal_rad']:+.4f} rad | "
            f"{r['mode_real_per_s']:+.4f} 1/s | {r['mode_imag_radps']:+.4f} rad/s |"
        )
    return "\n".join(lines)


__all__ = [
    "TrimError",
    "check_airframe",
    "format_check",
    "format_sensitivity",
    "mode_meaning",
    "sensitivity",
    "slowest_mode",
]
