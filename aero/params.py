"""Model parameters of the Evolution-EX small-scale helicopter (docs/MODEL.md, thesis nomenclature).

One frozen dataclass holds every number of the model; derived constants are cached properties.
Where the thesis text, its original code and docs/MODEL.md differ, the field's comment says which was chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class HeliParams:
    """Physical parameters, SI units. Defaults are docs/MODEL.md's values.

    Sources: "thesis" = the nomenclature table of the thesis; "code" = the thesis's original code as
    docs/MODEL.md reports it; "docs/MODEL.md" = a value docs/MODEL.md resolves where the thesis is silent
    or wrong.
    """

    # Rigid body.
    mass_kg: float = 11.5  # m, thesis
    gravity_mps2: float = 9.81  # g, docs/MODEL.md (not in thesis)
    ixx_kgm2: float = 0.3  # thesis
    iyy_kgm2: float = 1.6  # thesis
    izz_kgm2: float = 1.9  # docs/MODEL.md; thesis prints 2.0, which violates Ixx + Iyy >= Izz
    # Air and main rotor.
    air_density_kgpm3: float = 1.107  # rho, thesis
    rotor_speed_radps: float = 115.0  # Omega, thesis
    rotor_radius_m: float = 0.95  # R_mr, thesis
    blade_chord_m: float = 0.082  # c_mr, thesis
    blade_count: int = 2  # N, code
    lift_slope_per_rad: float = 5.49  # C_La, thesis
    lift_coeff_zero: float = 0.008  # C_L0, thesis
    drag_coeff_zero: float = 0.01  # C_D0, thesis
    hub_stiffness_nmprad: float = 255.0  # K_beta, thesis
    hub_z_m: float = -0.32  # z_cg: main hub z coordinate from the CG in FRD (negative = above), thesis
    # Tail rotor.
    tail_radius_m: float = 0.15  # R_tr, thesis
    tail_chord_m: float = 0.025  # c_tr, thesis
    tail_blade_count: int = 2  # N_tr, code
    tail_lift_slope_per_rad: float = 4.95  # C_La_tr, thesis
    tail_gear_ratio: float = 6.0  # n_tr = Omega_tr / Omega, thesis
    tail_hub_x_m: float = (
        -1.22
    )  # x_tr: tail hub x coordinate from the CG in FRD (negative = aft), thesis (there x_fus)
    downwash_factor: float = 1.0  # K_lambda, thesis
    # Fuselage.
    fuselage_area_x_m2: float = 0.1  # S_x, thesis
    fuselage_area_y_m2: float = 0.83  # S_y, thesis
    fuselage_area_z_m2: float = 0.51  # S_z, thesis
    # Empennage (3.34)-(3.37): the thesis gives equations but no values and its code has none: off by default.
    fin_area_m2: float = 0.0  # S_vt, docs/MODEL.md (off)
    fin_x_m: float = -1.1  # x_vt, fin centre of pressure x from CG (FRD); unused while S_vt = 0
    fin_z_m: float = -0.1  # z_vt, fin centre of pressure z from CG (FRD); unused while S_vt = 0
    fin_lift_slope_per_rad: float = 2.0  # C_La_vt; unused while S_vt = 0
    stab_area_m2: float = 0.0  # S_ht, docs/MODEL.md (off)
    stab_x_m: float = -0.9  # x_ht, stabilizer centre of pressure x from CG (FRD); unused while S_ht = 0
    stab_lift_slope_per_rad: float = 2.0  # C_La_ht; unused while S_ht = 0
    # Flapping and stabilizer bar.
    flap_time_constant_s: float = 0.04  # tau_f, thesis
    bar_time_constant_s: float = 0.2  # tau_s, thesis
    a_lon: float = 1.0  # A_lon, thesis
    b_lat: float = 0.9875  # B_lat, thesis
    a_b: float = -0.1  # A_b, thesis
    b_a: float = 0.1  # B_a, thesis
    k_mu: float = 1.0  # K_mu, code (no value in thesis)
    k_c: float = 0.3  # K_c, thesis K_s = 0.3 (code 0.3058)
    k_d: float = 0.3  # K_d, thesis K_s = 0.3 (code 0.3058)
    bar_lon_gain: float = 1.0  # C_lon: stabilizer bar gain on d_lon, thesis (printed as K_lon)
    bar_lat_gain: float = 0.98  # D_lat: stabilizer bar gain on d_lat, thesis (printed as K_lat)
    # Blade pitch offsets (rigging errors) that aero_wrench adds to the commanded U; 0 nominal.
    collective_offset_rad: float = 0.0  # heli_mj.airframe draws these; not in the thesis
    lateral_offset_rad: float = 0.0
    longitudinal_offset_rad: float = 0.0
    # Inflow model: "exact" piecewise momentum theory (3.54) or the thesis's regression "fit" (3.61).
    inflow: str = "exact"

    def __post_init__(self) -> None:
        if self.inflow not in ("exact", "fit"):
            raise ValueError(f"inflow must be 'exact' or 'fit', got {self.inflow!r}")
        i = np.array((self.ixx_kgm2, self.iyy_kgm2, self.izz_kgm2), dtype=float)  # (3,) or (3, N)
        if np.any(i.min(axis=0) <= 0) or np.any(2 * i.max(axis=0) > i.sum(axis=0)):
            raise ValueError(f"inertia {i.tolist()} kg m^2 violates the triangle inequality of a rigid body")

    @cached_property
    def tip_speed_mps(self) -> float:
        """Omega R, main rotor tip speed [m/s]."""
        return self.rotor_speed_radps * self.rotor_radius_m

    @cached_property
    def solidity(self) -> float:
        """sigma = N c / (pi R) (3.28) [-]."""
        return self.blade_count * self.blade_chord_m / (math.pi * self.rotor_radius_m)

    @cached_property
    def tail_solidity(self) -> float:
        """sigma_tr = N_tr c_tr / (pi R_tr) [-]."""
        return self.tail_blade_count * self.tail_chord_m / (math.pi * self.tail_radius_m)

    @cached_property
    def tail_speed_radps(self) -> float:
        """Omega_tr = n_tr Omega [rad/s]."""
        return self.tail_gear_ratio * self.rotor_speed_radps

    @cached_property
    def tail_tip_speed_mps(self) -> float:
        """Omega_tr R_tr [m/s]."""
        return self.tail_speed_radps * self.tail_radius_m

    @cached_property
    def k_thrust_n(self) -> float:
        """k_T = 1/4 rho pi R^4 Omega^2 sigma [N]."""
        r = self.rotor_radius_m
        return 0.25 * self.air_density_kgpm3 * math.pi * r**4 * self.rotor_speed_radps**2 * self.solidity

    @cached_property
    def k_torque_nm(self) -> float:
        """k_Q = 1/8 rho pi R^5 Omega^2 sigma C_La [N m]."""
        r = self.rotor_radius_m
        return (
            0.125
            * self.air_density_kgpm3
            * math.pi
            * r**5
            * self.rotor_speed_radps**2
            * self.solidity
            * self.lift_slope_per_rad
        )

    @cached_property
    def k_tail_thrust_n(self) -> float:
        """k_Ttr = 1/4 rho pi R_tr^4 Omega_tr^2 sigma_tr C_La_tr [N]."""
        r = self.tail_radius_m
        return (
            0.25
            * self.air_density_kgpm3
            * math.pi
            * r**4
            * self.tail_speed_radps**2
            * self.tail_solidity
            * self.tail_lift_slope_per_rad
        )

    @cached_property
    def hover_induced_velocity_mps(self) -> float:
        """V_h = sqrt(m g / (2 rho pi R^2)) (3.50) [m/s]."""
        return _sqrt(
            self.mass_kg * self.gravity_mps2 / (2 * self.air_density_kgpm3 * math.pi * self.rotor_radius_m**2)
        )

    @cached_property
    def hover_collective_rad(self) -> float:
        """d_col giving T = m g at mu = 0 with lambda_0 = V_h v_a(0) / (Omega R) (docs/MODEL.md) [rad]."""
        from aero.inflow import inflow_ratio

        lam0 = self.hover_induced_velocity_mps * float(inflow_ratio(0.0, self.inflow)) / self.tip_speed_mps
        t_free = self.k_thrust_n * (self.lift_coeff_zero * 2 / 3 - self.lift_slope_per_rad * lam0)
        return (self.mass_kg * self.gravity_mps2 - t_free) / (
            self.k_thrust_n * self.lift_slope_per_rad * 2 / 3
        )

    @cached_property
    def hover_torque_nm(self) -> float:
        """Q_h: main-rotor torque at mu = 0, T = m g, d_col = hover_collective_rad (docs/MODEL.md) [N m]."""
        from aero.inflow import inflow_ratio

        lam0 = self.hover_induced_velocity_mps * float(inflow_ratio(0.0, self.inflow)) / self.tip_speed_mps
        k_q = self.k_torque_nm
        return (
            k_q * (self.drag_coeff_zero / self.lift_slope_per_rad - 2 * lam0**2)
            + k_q * lam0 * 4 / 3 * self.hover_collective_rad
        )

    @cached_property
    def tail_hover_induced_velocity_mps(self) -> float:
        """V_htr = -sqrt(Q_h / (|x_tr| 2 rho pi R_tr^2)) (3.56 as docs/MODEL.md resolves it) [m/s]."""
        return -_sqrt(
            self.hover_torque_nm
            / (abs(self.tail_hub_x_m) * 2 * self.air_density_kgpm3 * math.pi * self.tail_radius_m**2)
        )

    @cached_property
    def has_blade_offsets(self) -> bool:
        """Whether any blade pitch offset is non-zero (for one airframe or a stack of them)."""
        return bool(
            np.any(self.collective_offset_rad)
            or np.any(self.lateral_offset_rad)
            or np.any(self.longitudinal_offset_rad)
        )

    @cached_property
    def has_empennage(self) -> bool:
        """Whether the fin or the stabilizer has area (both 0 by default, docs/MODEL.md)."""
        return bool(np.any(self.fin_area_m2) or np.any(self.stab_area_m2))

    @cached_property
    def inertia_diag_kgm2(self) -> tuple[float, float, float]:
        """(Ixx, Iyy, Izz) about the body FRD axes [kg m^2]."""
        return (self.ixx_kgm2, self.iyy_kgm2, self.izz_kgm2)


def _sqrt(x):
    """math.sqrt for a float (the fast scalar path keeps Python floats), np.sqrt for arrays (a batch of
    airframes, each field an (N,) array)."""
    return math.sqrt(x) if isinstance(x, float | int) else np.sqrt(x)
