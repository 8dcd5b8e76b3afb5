"""`heli export`: a SAC policy file to ONNX (agents.sac.export)."""

from __future__ import annotations

import argparse

from heli.args import UserError, output_file


def add_parser(add) -> None:
    """Declare `heli export` with add(name, **kwargs), the parent parser's subparser factory."""
    ex = add(
        "export",
        help="export a SAC policy to ONNX",
        description="Write the deterministic actor of a policy file as ONNX: input 'observation', the raw flat "
        "observation (N, obs_dim) float32 in SI units (the scaling is in the graph), output 'action' (N, a) in "
        "[-1, 1]; the metadata names the task, action mode and observation entries. The export is checked "
        "against torch before it is written. Fly it with heli eval --controller onnx:FILE.onnx.",
    )
    ex.add_argument("--controller", required=True, metavar="sac:PATH", help="the policy file to export")
    ex.add_argument(
        "--out", required=True, metavar="FILE.onnx", type=output_file(".onnx"), help="ONNX file to write"
    )
    ex.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from agents.controllers import sac_policy_file
    from agents.sac.export import export_onnx

    if not args.controller.startswith("sac:"):
        raise UserError(
            f"--controller must be sac:PATH (a policy file of heli train), got {args.controller!r}"
        )
    if not args.out.endswith(".onnx"):
        raise UserError(f"--out must be an .onnx file, got {args.out!r}")
    policy = sac_policy_file(args.controller)
    try:
        info = export_onnx(policy, args.out)  # an OSError (a full disk) is main's: one line, exit 1
    except RuntimeError as e:
        raise UserError(str(e).splitlines()[0]) from None
    print(
        f"wrote {info['path']}: {info['parameters']:,} parameters, {info['bytes']:,} bytes; onnxruntime "
        f"matches torch to {info['max_abs_error']:.1e} on {info['observations']:,} random observations"
    )
    print(f"fly it with: heli eval --controller onnx:{info['path']}")
    return 0
