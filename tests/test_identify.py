"""Flight logs and identification (heli_mj.flight_log, agents.excitation, agents.identify, `heli identify`):
logs read back as flown, bad logs are one line, and a fit recovers a drawn airframe from its own logs."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import aero
from agents import identify
from agents.controllers import open_controller
from agents.evaluate import fly_many
from agents.excitation import excitation_duration_s, excited, multistep_rad
from heli_mj import flight_log
from heli_mj.airframe import draw_airframe
from heli_mj.flight_log import LogError

NOMINAL = aero.HeliParams()
TRUTH = draw_airframe(np.random.RandomState(3), 0.2, NOMINAL)
"""An airframe of the robustness benchmark's spread (0.2), which no fit is told."""


def _base(truth: aero.HeliParams, names, **wrong) -> aero.HeliParams:
    """What a user knows: the truth where measured (mass weighed, inertia swung, ...), the nominal value of
    each parameter to fit, and any `wrong` values."""
    return dataclasses.replace(truth, **{n: getattr(NOMINAL, n) for n in names}, **wrong)


def _relative_errors(fit: identify.Fit, truth: aero.HeliParams) -> dict[str, float]:
    """Each estimate's error, relative to the true value (the rigging offsets: to the 0.01 rad they are
    drawn within)."""
    scale = {n: 0.01 if n in identify.AIRFRAME_OFFSETS else abs(getattr(truth, n)) for n in fit.names}
    return {n: abs(v - getattr(truth, n)) / scale[n] for n, v in zip(fit.names, fit.estimate, strict=True)}


@pytest.fixture(scope="module")
def flights():
    """Two LQR hovers from the set-point on TRUTH with the multisteps on top (long enough for all four)."""
    duration = excitation_duration_s() + 0.3
    return fly_many(
        excited(open_controller("lqr")), "hover", [0, 1], np.zeros((2, 3)), duration, None, [TRUTH] * 2
    )


@pytest.fixture(scope="module")
def logs(flights, tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    paths = []
    for k, f in enumerate(flights):
        paths.append(folder / f"{k}.csv")
        flight_log.write_log(paths[-1], f, {"airframe": "evolution_ex", "task": "hover"})
    return [flight_log.read_log(p) for p in paths]


def test_a_log_reads_back_as_the_flight(flights, logs):
    for flight, log in zip(flights, logs, strict=True):
        np.testing.assert_array_equal(log.time_s, flight.time_s)
        np.testing.assert_array_equal(log.state, flight.state)
        np.testing.assert_array_equal(log.controls, flight.controls)
        np.testing.assert_array_equal(log.wind_ned, flight.wind_ned)
    assert logs[0].meta["airframe"] == "evolution_ex" and logs[0].meta["format"] == flight_log.FORMAT


def test_the_multisteps_are_3211_on_each_axis_in_turn():
    dt = 0.03
    t = np.arange(0, excitation_duration_s(), dt)
    u = multistep_rad(t, np.ones(4), dt)
    for axis in range(4):
        on = np.flatnonzero(u[:, axis])
        assert np.all(u[:, [a for a in range(4) if a != axis]][on] == 0)  # one axis at a time
        signs = np.sign(u[on, axis])
        runs = [len(list(g)) for _, g in __import__("itertools").groupby(signs)]
        assert runs == [15, 10, 5, 5] and signs[0] == 1  # 3, 2, 1, 1 units of 0.15 s, + - + -


def test_a_noise_free_fit_recovers_every_parameter_within_one_percent(logs):
    fit = identify.fit(logs, _base(TRUTH, identify.DEFAULT_FIT), identify.DEFAULT_FIT)
    errors = _relative_errors(fit, TRUTH)
    assert max(errors.values()) < 0.01, errors
    assert fit.cost_after < 1e-6 * fit.cost_before


def test_a_model_wrong_by_ten_percent_in_one_parameter_fails_the_fit(logs):
    """The same fit with the (unfitted) rotor speed 10 % off: the estimates miss the truth by more than the
    1 % the test above asks, so that test fails for a wrong model."""
    names = identify.DEFAULT_FIT
    wrong = _base(TRUTH, names, rotor_speed_radps=1.1 * TRUTH.rotor_speed_radps)
    fit = identify.fit(logs, wrong, names)
    assert max(_relative_errors(fit, TRUTH).values()) > 0.01
    assert fit.cost_after > 1.0  # the right model fits these logs to rounding (cost ~1e-21)


def test_with_typical_sensors_the_estimates_are_within_five_percent_and_their_errors_cover_them(flights):
    names = ("tail_lift_slope_per_rad", "flap_time_constant_s", "hub_stiffness_nmprad", "lateral_offset_rad")
    sigma, delay = flight_log.state_sigma("typical")
    noisy = []
    for k, f in enumerate(flights):
        seen = flight_log.measured(f, sigma, delay, seed=100 + k)
        noisy.append(flight_log.FlightLog(seen.time_s, seen.state, seen.controls, seen.wind_ned,
                                          {"sensor_delay_steps": str(delay)}))  # fmt: skip
    fit = identify.fit(noisy, _base(TRUTH, names), names, sigma_by_state=sigma)
    errors = _relative_errors(fit, TRUTH)
    assert max(errors.values()) < 0.05, errors
    z = (fit.estimate - np.array([getattr(TRUTH, n) for n in names])) / fit.std_error
    assert np.all(np.abs(z) < 4), dict(zip(names, z, strict=True))  # the errors are not tiny either


def test_a_log_without_excitation_is_refused_naming_the_parameters(tmp_path):
    """A trim flight from the set-point does not move: nothing in it depends on the parameters."""
    f = fly_many("trim", "hover", [0], np.zeros((1, 3)), 1.0)[0]
    flight_log.write_log(tmp_path / "still.csv", f, {})
    with pytest.raises(LogError, match="too little excitation"):
        identify.fit([flight_log.read_log(tmp_path / "still.csv")], NOMINAL, ("flap_time_constant_s",))


GOOD = "# heli-mj flight log 1\n" + ",".join(flight_log.COLUMNS) + "\n"


def _rows(n: int = 3) -> list[list[str]]:
    rows = []
    for k in range(n):
        row = ["0.0"] * len(flight_log.COLUMNS)
        row[0] = repr(0.03 * k)
        rows.append(row)
    rows[-1][17:21] = [""] * 4  # the last sample has no controls after it
    return rows


def _text(rows, header=flight_log.COLUMNS, first="# heli-mj flight log 1") -> str:
    return first + "\n" + ",".join(header) + "\n" + "\n".join(",".join(r) for r in rows) + "\n"


def _edited(column: str, row: int, value: str) -> str:
    rows = _rows()
    rows[row][flight_log.COLUMNS.index(column)] = value
    return _text(rows)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            _text(_rows(), header=[c for c in flight_log.COLUMNS if c != "q_b_radps"]),
            "missing column q_b_radps",
        ),
        (_edited("theta_rad", 1, "nan"), "theta_rad is not a finite number at row 2"),
        (_edited("time_s", 2, "0.0"), "time_s does not increase at row 3"),
        (_edited("phi_rad", 1, "12.0"), "phi_rad = 12 at row 2 is outside its physical range"),  # degrees
        (_edited("col_rad", 0, "8.5"), "col_rad = 8.5 at row 1 is outside its physical range"),
        (_text(_rows(), first="time,x"), "not a heli-mj flight log"),
        (_edited("u_b_mps", 0, "fast"), "u_b_mps: 'fast' is not a number"),
    ],
)
def test_each_bad_log_is_one_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=message) as e:
        flight_log.read_log(path)
    assert "\n" not in str(e.value) and str(path) in str(e.value)


def test_heli_identify_refuses_a_bad_log_in_one_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text(_edited("theta_rad", 1, "nan"))
    out = subprocess.run(
        [sys.executable, "-m", "heli", "identify", str(path), "--out", str(tmp_path / "fit.toml")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "theta_rad is not a finite number" in out.stderr and not (tmp_path / "fit.toml").exists()


def test_heli_eval_logs_a_sweep_and_heli_identify_writes_an_airframe_file(tmp_path):
    """The loop as a user runs it: `heli eval --excite --log DIR`, then `heli identify DIR/*.csv`."""
    from aero.airframe_file import read_airframe

    heli = [sys.executable, "-m", "heli"]
    duration = f"{excitation_duration_s() + 0.3:.2f}"
    eval_cmd = [*heli, "eval", "--controller", "lqr", "--excite", "--log", str(tmp_path / "logs"),
                "--duration", duration, "--no-progress"]  # fmt: skip
    subprocess.run(eval_cmd, check=True, capture_output=True, text=True)
    paths = sorted((tmp_path / "logs").glob("*.csv"))
    assert len(paths) == 27
    out = subprocess.run(
        [*heli, "identify", str(paths[13]), "--fit", "flap_time_constant_s,hub_stiffness_nmprad",
         "--out", str(tmp_path / "fitted.toml")],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "flap_time_constant_s" in out.stdout and "held out" in out.stdout
    fitted = read_airframe(tmp_path / "fitted.toml")
    # the logs flew the nominal airframe: the fit finds it again
    assert fitted.params.flap_time_constant_s == pytest.approx(NOMINAL.flap_time_constant_s, rel=1e-6)
    assert fitted.params.hub_stiffness_nmprad == pytest.approx(NOMINAL.hub_stiffness_nmprad, rel=1e-6)
    assert "heli identify" in fitted.sources["params.hub_stiffness_nmprad"]
