"""Pure-numpy flight dynamics of a small single-rotor helicopter (MODEL.md): NED inertial, FRD body, SI.

Every term takes Python floats or numpy arrays with leading batch axes.
"""

from aero.inflow import induced_velocity, inflow_ratio, inflow_ratio_exact, inflow_ratio_fit
from aero.params import HeliParams
from aero.reference import simulate_reference, step_reference
from aero.rigid_body import aero_outputs, rotation_body_to_ned, state_derivative
from aero.state import INPUT_NAMES, STATE_NAMES
from aero.trim import hover_trim, linearize
from aero.wrench import AeroOutput, aero_wrench

__all__ = [
    "INPUT_NAMES",
    "STATE_NAMES",
    "AeroOutput",
    "HeliParams",
    "aero_outputs",
    "aero_wrench",
    "hover_trim",
    "induced_velocity",
    "inflow_ratio",
    "inflow_ratio_exact",
    "inflow_ratio_fit",
    "linearize",
    "rotation_body_to_ned",
    "simulate_reference",
    "state_derivative",
    "step_reference",
]
