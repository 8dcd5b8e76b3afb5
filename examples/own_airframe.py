"""Your own helicopter, starting from the X-Cell 60's file (docs/airframes.md, "A worked example").

Reads airframes/xcell60.toml, makes a copy 0.5 kg heavier (a bigger battery) with its inertia scaled with
it, writes it as your own file, checks it as `heli airframe check` does, and flies the LQR designed for it
from the 27 starts of `hover`:

    python examples/own_airframe.py --out my_xcell.toml
"""

from __future__ import annotations

import argparse
import dataclasses

from aero.airframe_file import read_airframe, write_airframe
from agents.airframe_check import check_airframe, format_check
from agents.evaluate import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="my_xcell.toml", help="the airframe file to write")
    parser.add_argument("--extra-kg", type=float, default=0.5, help="mass added to the X-Cell [kg]")
    args = parser.parse_args()

    xcell = read_airframe("xcell60")
    p = xcell.params
    scale = (p.mass_kg + args.extra_kg) / p.mass_kg  # the battery sits near the CG: inertia grows as mass
    heavier = dataclasses.replace(
        p, mass_kg=p.mass_kg * scale, ixx_kgm2=p.ixx_kgm2 * scale, iyy_kgm2=p.iyy_kgm2 * scale,
        izz_kgm2=p.izz_kgm2 * scale,
    )  # fmt: skip
    sources = dict(xcell.sources)
    for field in ("mass_kg", "ixx_kgm2", "iyy_kgm2", "izz_kgm2"):
        sources[f"params.{field}"] = (
            f"weighed: the X-Cell's {sources[f'params.{field}']}, +{args.extra_kg} kg battery"
        )
    mine = dataclasses.replace(xcell, name="my_xcell", params=heavier, sources=sources)
    write_airframe(args.out, mine)
    print(f"wrote {args.out}")

    print(format_check(check_airframe(read_airframe(args.out))))
    doc, _ = evaluate("lqr", "hover", task_kwargs={"airframe": args.out}, progress=False)
    s = doc["summary"]
    print(f"lqr on {doc['airframe']['name']} ({doc['airframe']['digest']}), hover: {s['success']}/27 starts, "
          f"max settle {s['max_settle_time_s']:.2f} s")  # fmt: skip


if __name__ == "__main__":
    main()
