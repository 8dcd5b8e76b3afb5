"""The base airframe chosen by name, file or object everywhere (heli_mj.load, the batched environment,
Gymnasium, `heli eval --airframe`), recorded in an evaluation JSON, the controllers designed for it, and a
policy that refuses an airframe it was not trained for."""

from __future__ import annotations

import json

import numpy as np
import pytest

import aero
import heli_mj
from aero.airframe_file import AIRFRAMES_DIR, read_airframe
from agents.controllers import make_controller
from heli.cli import main
from heli_mj.batched_env import BatchedEnvironment


@pytest.fixture(scope="module")
def heavier(tmp_path_factory):
    """An Evolution-EX 1 kg heavier with a stiffer hub, as a user's own file."""
    text = (AIRFRAMES_DIR / "evolution_ex.toml").read_text()
    text = text.replace('name = "evolution_ex"', 'name = "heavier_ex"')
    text = text.replace("mass_kg = { value = 11.5,", "mass_kg = { value = 12.5,")
    text = text.replace("hub_stiffness_nmprad = { value = 255.0,", "hub_stiffness_nmprad = { value = 300.0,")
    path = tmp_path_factory.mktemp("airframes") / "heavier_ex.toml"
    path.write_text(text)
    return path


def test_every_way_in_flies_the_same_base_airframe(heavier):
    import gymnasium

    import heli_mj.gym

    airframe = read_airframe(heavier)
    single = heli_mj.load("hover", task_kwargs={"airframe": str(heavier)})
    batched = BatchedEnvironment("hover", seeds=0, n=2, airframe=airframe)
    gym = gymnasium.make("heli_mj/Hover-v1", task_kwargs={"airframe": str(heavier)})
    for definition in (single.definition, batched.definition, gym.unwrapped.dm_env.task.definition):
        assert definition.airframe == airframe and definition.params.mass_kg == 12.5
    assert single.physics.params.hub_stiffness_nmprad == 300.0
    assert batched.physics.model.body_mass[1] == gym.unwrapped.dm_env.physics.model.body_mass[1] == 12.5


def test_the_lqr_is_designed_for_the_chosen_airframe(heavier):
    env = heli_mj.load("hover", task_kwargs={"airframe": str(heavier)})
    nominal = heli_mj.load("hover")
    for spec in ("lqr", "lqi", "lqr_oracle"):
        mine, theirs = make_controller(spec, env), make_controller(spec, nominal)
        _, u_trim = aero.hover_trim(read_airframe(heavier).params)
        np.testing.assert_array_equal(mine.u_trim, u_trim)
        assert mine.u_trim[0] > theirs.u_trim[0] + 0.005  # more collective for 1 kg more
        assert not np.allclose(mine.gain, theirs.gain)


def test_heli_eval_flies_and_records_the_airframe(heavier, tmp_path, capsys):
    out = tmp_path / "eval.json"
    code = main(
        ["eval", "--controller", "lqr", "--airframe", str(heavier), "--no-progress", "--json", str(out)]
    )
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["airframe"] == {"name": "heavier_ex", "digest": read_airframe(heavier).digest}
    assert doc["summary"]["success"] == 27


def test_a_policy_refuses_an_airframe_it_was_not_trained_for(heavier, capsys):
    args = ["eval", "--controller", "sac:hover_sac.pt", "--airframe", str(heavier), "--no-progress"]
    assert main([*args, "--duration", "0.3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    ex, mine = read_airframe("evolution_ex"), read_airframe(heavier)
    assert f"trained for airframe evolution_ex ({ex.digest}), not heavier_ex ({mine.digest})" in err
    assert "--any-airframe" in err
    assert main([*args, "--duration", "0.3", "--any-airframe"]) == 0


def test_heli_robust_draws_its_airframes_around_the_chosen_base():
    from agents.robust import robust

    doc = robust("lqr", count=1, factors="airframes", airframe="xcell60", progress=False)
    assert doc["airframe"]["name"] == "xcell60"
    base = read_airframe("xcell60").params.mass_kg
    masses = {e["airframe"]["mass_kg"] for e in doc["episodes"]}
    assert len(masses) == 1 and 0.8 * base <= masses.pop() <= 1.2 * base
