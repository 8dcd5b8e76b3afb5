"""`heli export` to ONNX and the `onnx:PATH` controller: the same actions and flights as the torch policy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest

import heli_mj
from agents.controllers import make_controller
from agents.errors import CheckpointError
from agents.evaluate import evaluate
from agents.onnx_policy import ONNX_FORMAT, OnnxPolicy, load_onnx_policy
from agents.sac.export import export_onnx, observation_sizes, sample_observations
from agents.sac.policy import load_policy
from benchmarks.inference import bench_inference
from heli.cli import main

SHIPPED = Path(__file__).resolve().parents[1] / "policies" / "hover_sac.pt"
HELI = str(Path(sys.executable).with_name("heli"))


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("onnx") / "hover_sac.onnx"
    return out, export_onnx(SHIPPED, out)


def test_export_is_a_valid_onnx_model_with_the_policy_metadata(exported):
    path, info = exported
    onnx.checker.check_model(str(path), full_check=True)
    model = onnx.load(str(path))
    meta = {p.key: p.value for p in model.metadata_props}
    policy = load_policy(SHIPPED)
    assert meta["heli_mj.format"] == ONNX_FORMAT
    assert meta["heli_mj.task"] == "hover" and meta["heli_mj.action_mode"] == "direct"
    assert json.loads(meta["heli_mj.observation_keys"]) == policy.keys
    assert sum(json.loads(meta["heli_mj.observation_sizes"])) == len(policy.scale)
    assert int(meta["heli_mj.action_size"]) == 4
    # the batch axis is symbolic, the feature axes fixed
    (inp,), (out,) = model.graph.input, model.graph.output
    assert inp.type.tensor_type.shape.dim[0].dim_param and out.type.tensor_type.shape.dim[0].dim_param
    assert inp.type.tensor_type.shape.dim[1].dim_value == len(policy.scale)
    assert info["bytes"] == path.stat().st_size
    assert info["parameters"] == sum(p.numel() for p in policy.net.parameters())
    assert info["bytes"] > 4 * info["parameters"]  # float32 weights are stored in the file


def test_onnxruntime_matches_torch_to_1e_5_on_10000_observations(exported):
    path, _ = exported
    policy, onnx_policy = load_policy(SHIPPED), load_onnx_policy(path)
    observations = sample_observations(policy, 10_000, seed=1)
    torch_actions, onnx_actions = policy.act(observations), onnx_policy.act(observations)
    assert onnx_actions.shape == (10_000, 4) and onnx_actions.dtype == np.float64
    assert np.max(np.abs(onnx_actions - torch_actions)) <= 1e-5
    assert np.std(torch_actions, axis=0).min() > 0.05  # the draws do move the actions
    # leading axes and a single observation behave as SACPolicy's
    grid = {k: v.reshape(100, 100, -1) for k, v in observations.items()}
    np.testing.assert_array_equal(onnx_policy.act(grid), onnx_actions.reshape(100, 100, 4))
    one = {k: v[7] for k, v in observations.items()}
    assert onnx_policy.act(one).shape == (4,)
    np.testing.assert_allclose(onnx_policy.act(one), torch_actions[7], atol=1e-5)


def test_onnx_controller_checks_the_environment(exported):
    path, _ = exported
    policy = make_controller(f"onnx:{path}", heli_mj.load("hover"))
    assert isinstance(policy, OnnxPolicy) and policy.name == f"onnx:{path}"
    with pytest.raises(CheckpointError, match="12"):
        make_controller(f"onnx:{path}", heli_mj.load("hover", task_kwargs={"action_mode": "gains"}))
    assert observation_sizes(["controls", "reference_velocity"]) == [4, 3]


def test_heli_eval_onnx_gives_the_same_flights_as_the_pt(exported, tmp_path):
    path, _ = exported
    doc_path = tmp_path / "onnx_eval.json"
    r = subprocess.run([HELI, "eval", "--controller", f"onnx:{path}", "--task", "hover", "--json",
                        str(doc_path)], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    onnx_doc = json.loads(doc_path.read_text())
    pt_doc, _ = evaluate(f"sac:{SHIPPED}", "hover", progress=False)
    assert onnx_doc["summary"]["success"] == pt_doc["summary"]["success"] == 27
    for a, b in zip(onnx_doc["episodes"], pt_doc["episodes"], strict=True):
        assert a["start"] == b["start"] and a["success"] == b["success"]
        assert a["settle_time_s"] == b["settle_time_s"]
        assert a["final_position_error_m"] == pytest.approx(b["final_position_error_m"], abs=1e-6)


def _one_error_line(capsys, *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"heli {argv[0]}: error:"), err
    return err[0]


def test_bad_export_and_onnx_inputs_are_one_line_and_lose_nothing(exported, tmp_path, capsys):
    path, _ = exported
    corrupt_pt, corrupt_onnx = tmp_path / "c.pt", tmp_path / "c.onnx"
    corrupt_pt.write_bytes(b"\x80\x02not a checkpoint")
    corrupt_onnx.write_bytes(b"not an onnx model")
    keep = tmp_path / "keep.onnx"
    keep.write_bytes(b"earlier export")
    a_file = tmp_path / "file"
    a_file.write_text("")
    cases = [
        (["export", "--controller", "sac:/no/such.pt", "--out", str(keep)], "no checkpoint"),
        (["export", "--controller", f"sac:{corrupt_pt}", "--out", str(keep)], "cannot read checkpoint"),
        (["export", "--controller", "lqr", "--out", str(keep)], "sac:PATH"),
        (["export", "--controller", f"sac:{SHIPPED}", "--out", str(tmp_path / "p.pt")], ".onnx"),
        (["eval", "--controller", "onnx:/no/such.onnx"], "no ONNX policy"),
        (["eval", "--controller", f"onnx:{corrupt_onnx}"], "cannot read ONNX policy"),
        (["eval", "--controller", f"onnx:{path}", "--action-mode", "gains"], "12"),
    ]
    for argv, message in cases:
        assert message in _one_error_line(capsys, *argv)
    blocked = ["export", "--controller", f"sac:{SHIPPED}", "--out", str(a_file / "p.onnx")]
    assert "cannot write" in _one_error_line(capsys, *blocked)  # a file where a folder should be
    assert keep.read_bytes() == b"earlier export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.onnx", "c.pt", "file", "keep.onnx"]
    # a valid ONNX model that is not a heli-mj policy
    model = onnx.load(str(path))
    del model.metadata_props[:]
    foreign = tmp_path / "foreign.onnx"
    foreign.write_bytes(model.SerializeToString())
    assert "not a heli-mj ONNX policy" in _one_error_line(capsys, "eval", "--controller", f"onnx:{foreign}")
    # non-finite weights, which the ONNX file itself does not refuse
    model = onnx.load(str(path))
    weight = model.graph.initializer[0]
    values = onnx.numpy_helper.to_array(weight).copy()
    values[...] = np.nan
    weight.CopyFrom(onnx.numpy_helper.from_array(values, weight.name))
    nan = tmp_path / "nan.onnx"
    nan.write_bytes(model.SerializeToString())
    assert "its actions are not finite" in _one_error_line(capsys, "eval", "--controller", f"onnx:{nan}")


def test_a_shipped_policy_is_exported_by_its_name(tmp_path, capsys):
    assert main(["export", "--controller", "sac:hover_sac", "--out", str(tmp_path / "h.onnx")]) == 0
    assert "onnxruntime matches torch" in capsys.readouterr().out and (tmp_path / "h.onnx").is_file()


def test_bench_inference_reports_both_runtimes(exported):
    path, _ = exported
    doc = bench_inference(SHIPPED, path, rounds=1, min_time_s=0.01, pin_core=False)
    for key in ("onnxruntime_network_us", "torch_network_us", "onnxruntime_act_us", "torch_act_us"):
        assert 0 < doc[key] < 1e5 and len(doc["samples"][key]) == 1
