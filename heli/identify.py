"""`heli identify`: estimate an airframe's parameters from flight logs (agents.identify) and write the fitted
airframe file every command takes (`--airframe FITTED.toml`)."""

from __future__ import annotations

import argparse

from heli.args import UserError


def add_parser(add) -> None:
    """Declare `heli identify` with add(name, **kwargs), the parent parser's subparser factory."""
    from agents.identify import DEFAULT_FIT, FITTABLE

    p = add(
        "identify",
        help="fit an airframe's parameters to flight logs",
        description="Estimate parameters of a base airframe from flight logs (heli eval --log DIR --excite) by "
        "output error over short windows (multiple shooting on the simulator itself, scipy's least_squares), "
        "print each estimate with its standard error and the pairs the logs cannot tell apart, fly held-out "
        "windows open loop on the fitted and the base airframe, and write the fitted airframe file "
        "(docs/identification.md).",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="flight logs (CSV, heli_mj.flight_log's format)")
    p.add_argument("--airframe", default=None, metavar="NAME|FILE",
                   help="the base airframe whose parameters are fitted (default: the logs' header, else evolution_ex)")  # fmt: skip
    p.add_argument("--fit", default=",".join(DEFAULT_FIT), metavar="NAMES",
                   help=f"comma-separated parameters to fit (default: %(default)s; any of {', '.join(FITTABLE)})")  # fmt: skip
    p.add_argument("--out", required=True, metavar="FILE.toml", help="the fitted airframe file to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from aero.airframe_file import Airframe, AirframeError, read_airframe, write_airframe
    from agents.identify import checked_names, fit, validate
    from heli_mj.files import atomic_path
    from heli_mj.flight_log import LogError, read_log, state_sigma

    if not args.out.endswith(".toml"):
        raise UserError(f"--out must be a .toml file, got {args.out!r}")
    try:
        names = checked_names([n.strip() for n in args.fit.split(",") if n.strip()])
        logs = [read_log(path) for path in args.logs]
        base = read_airframe(
            args.airframe or logs[0].meta.get("airframe", "").split(" ")[0] or "evolution_ex"
        )
        sensors = {log.meta.get("sensors", "perfect") for log in logs}
        if len(sensors) != 1:
            raise UserError(f"the logs come from different sensors {sorted(sensors)}; fit them separately")
        sigma, _ = state_sigma(sensors.pop())
        result = fit(logs, base.params, names, sigma_by_state=sigma if sigma.any() else None)
        check = validate(logs, result.params, base.params, sigma_by_state=sigma if sigma.any() else None)
    except (LogError, AirframeError, ValueError) as e:
        raise UserError(str(e).splitlines()[0]) from None
    print(report(result, check, base.name))
    sources = dict(base.sources)
    for name, value, err in zip(result.names, result.estimate, result.std_error, strict=True):
        sources[f"params.{name}"] = (
            f"heli identify from {len(logs)} log(s): {value:.6g} +- {err:.2g} (1 sigma)"
        )
    stem = args.out.rsplit("/", 1)[-1].removesuffix(".toml")
    fitted = Airframe(stem, result.params, dict(base.geometry), sources, dict(base.reference),
                      f"{base.name} with {', '.join(result.names)} fitted to flight logs")  # fmt: skip
    with atomic_path(args.out) as tmp:
        write_airframe(tmp, fitted)
    print(f"wrote {args.out} ({fitted.label})")
    return 0


def report(result, check, base_name: str) -> str:
    """The fit's table: each estimate, its standard error, its change from the base; the confounded pairs;
    the held-out flights."""
    lines = [f"fitted {len(result.names)} parameters of {base_name} on {result.windows} windows "
             f"(cost {result.cost_before:.4g} -> {result.cost_after:.4g})",
             f"{'parameter':<28} {'estimate':>12} {'std error':>10}"]  # fmt: skip
    for name, value, err in zip(result.names, result.estimate, result.std_error, strict=True):
        lines.append(f"{name:<28} {value:>12.6g} {err:>10.2g}")
    for a, b, r in result.confounded():
        lines.append(f"not told apart by these logs: {a} and {b} (correlation {r:+.3f})")
    lines.append(
        f"held out: {check.windows} flights of {check.duration_s:.1f} s open loop: position error "
        f"{check.position_rms_m:.3g} m (base {check.base_position_rms_m:.3g} m), attitude "
        f"{check.attitude_rms_rad:.3g} rad (base {check.base_attitude_rms_rad:.3g} rad); sensor noise alone "
        f"{check.noise_position_m:.3g} m, {check.noise_attitude_rad:.3g} rad"
    )
    return "\n".join(lines)
