"""`heli eval --log DIR`: one flight log per episode (heli_mj.flight_log), as its sensors saw it."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from heli_mj.flight import FlightRecord
from heli_mj.flight_log import measured, state_sigma, write_log


def write_episode_logs(
    folder: str | Path, doc: dict, flights: Sequence[FlightRecord], task_kwargs: dict | None, controller: str
) -> list[Path]:
    """Write each flight of an evaluation as DIR/TASK_seedS_startI.csv and return the paths.

    With the `sensors` task option the log holds what they measured (their noise, drawn from the episode's
    seed, and their delay: `sensor_delay_steps` in the header); the controls are the applied ones.
    """
    options = dict(task_kwargs or {})
    sensors = options.get("sensors", "perfect")
    sigma, delay = state_sigma(sensors)
    sensors_name = sensors if isinstance(sensors, str) else getattr(sensors, "name", "custom")
    airframe = options.get("airframe", "evolution_ex")
    airframe_name = airframe if isinstance(airframe, str) else getattr(airframe, "label", "custom")
    paths = []
    for k, (episode, flight) in enumerate(zip(doc["episodes"], flights, strict=True)):
        seed = int(episode.get("seed", doc.get("seed", 0)))
        path = Path(folder) / f"{flight.task}_seed{seed}_start{k % 27:02d}.csv"
        meta = {
            "airframe": airframe_name,
            "task": flight.task,
            "controller": controller,
            "seed": seed,
            "start_ned_m": " ".join(f"{v:g}" for v in flight.start_ned),
            "sensors": sensors_name,
            "sensor_delay_steps": delay,
            "control_step_s": flight.control_step_s,
        }
        seen = measured(flight, sigma, delay, seed) if sigma.any() or delay else flight
        write_log(path, seen, meta)
        paths.append(path)
    return paths
