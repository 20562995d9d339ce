"""A policy file without pickles: sb3-infonav export, load_policy, and the plain-loop example."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_infonav import InfoNavA2C, TDA3CPolicy, export_policy, load_policy
from sb3_infonav.pretrain import PretrainedEncoder
from sb3_infonav.torch_layers import make_encoder

ENV = "InfoNav/TestHouse-v0"
ROOT = Path(__file__).resolve().parents[1]
#: subprocesses train tiny models too (see one_torch_thread)
SUB_ENV = dict(os.environ, OMP_NUM_THREADS="1")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def trained_model(policy: str = "MultiInputPolicy", **policy_kwargs) -> InfoNavA2C:
    env = make_vec_env(ENV, n_envs=2, seed=0, env_kwargs=dict(resolution=16))
    kwargs = dict(state_dim=16, controller_arch=(16,), **policy_kwargs)
    if policy == "MultiInputPolicy":
        kwargs.setdefault("latent_dim", 8)
    # f "pretrained": weights from another seed, as sb3-infonav pretrain would hand them in
    th.manual_seed(123)
    f = make_encoder("light", (3, 16, 16), 16)
    pretrained = PretrainedEncoder({k: v.clone() for k, v in f.state_dict().items()}, {"encoder": "light", "state_dim": 16})
    model = InfoNavA2C(policy, env, n_steps=5, seed=0, device="cpu", encoder_weights=pretrained, policy_kwargs=kwargs)
    model.learn(200)  # the frozen f's cache now holds the states of the images seen in training
    return model


def same_actions(model: InfoNavA2C, policy, steps: int = 25) -> None:
    env = make_vec_env(ENV, n_envs=3, seed=1, env_kwargs=dict(resolution=16))
    obs = env.reset()  # channel-last, batches of 3, as a user's loop gives them
    state = starts = None  # a recurrent policy's state, carried as a user's loop carries it
    for step in range(steps):
        a_model, _ = model.predict(obs, state, starts, deterministic=True)
        a_policy, _ = policy.predict(obs, state, starts, deterministic=True)
        np.testing.assert_array_equal(a_model, a_policy)
        th.manual_seed(step)
        s_model, state_model = model.predict(obs, state, starts, deterministic=False)
        th.manual_seed(step)
        s_policy, state = policy.predict(obs, state, starts, deterministic=False)
        np.testing.assert_array_equal(s_model, s_policy)
        if state is not None:
            # the model's frozen f reads its cached states, the export computes them: equal to rounding
            np.testing.assert_allclose(np.asarray(state_model), np.asarray(state), atol=1e-6)
        obs, _, starts, _ = env.step(s_model)


@pytest.mark.parametrize(
    "policy, kwargs",
    [
        ("MultiInputPolicy", dict(freeze_encoder=True)),
        ("MultiInputPolicy", dict(freeze_encoder=True, state_adapter=True)),
        ("TDA3CPolicy", {}),
        ("GatedLSTMPolicy", dict(freeze_encoder=True)),
    ],
)
def test_an_exported_policy_acts_as_the_model(tmp_path, policy, kwargs):
    model = trained_model(policy, **kwargs)
    if kwargs.get("freeze_encoder"):
        assert len(model.policy.features_extractor._state_cache) > 0
    out = export_policy(model, tmp_path / "policy")
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "policy.pt"]
    state = th.load(out / "policy.pt", weights_only=True)  # tensors only: loads without unpickling code
    assert all(isinstance(v, th.Tensor) for v in state.values())
    config = json.loads((out / "config.json").read_text())
    assert config["policy_class"] == ("InfoNavPolicy" if policy == "MultiInputPolicy" else policy)
    loaded = load_policy(out)
    assert type(loaded) is type(model.policy) and not loaded.training
    same_actions(model, loaded)
    if policy == "TDA3CPolicy":
        assert isinstance(loaded, TDA3CPolicy)


def test_export_from_the_command_line_and_the_plain_loop_example(tmp_path):
    model = trained_model(freeze_encoder=True)
    model.save(tmp_path / "model.zip")
    run = [sys.executable, "-m", "sb3_infonav.cli", "export", str(tmp_path / "model.zip"), "--out", str(tmp_path / "policy")]
    proc = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, timeout=300, env=SUB_ENV)
    assert proc.returncode == 0, proc.stderr
    assert "load with sb3_infonav.load_policy" in proc.stdout
    same_actions(InfoNavA2C.load(tmp_path / "model.zip"), load_policy(tmp_path / "policy"), steps=10)

    example = [sys.executable, str(ROOT / "docs" / "run_exported_policy.py"), str(tmp_path / "policy"), "--env", ENV]
    proc = subprocess.run(
        [*example, "--episodes", "3"], cwd=tmp_path, capture_output=True, text=True, timeout=300, env=SUB_ENV
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("episode ") == 3 and "success rate" in proc.stdout

    # what the loader refuses, each with one message
    bad = [sys.executable, "-m", "sb3_infonav.cli", "export", str(tmp_path / "missing.zip"), "--out", str(tmp_path / "x")]
    proc = subprocess.run(bad, cwd=tmp_path, capture_output=True, text=True, timeout=300, env=SUB_ENV)
    assert proc.returncode != 0 and proc.stderr.strip().startswith("sb3-infonav export: error: model file")
    assert not (tmp_path / "x").exists()


def test_load_policy_refuses_what_it_cannot_read(tmp_path):
    with pytest.raises(FileNotFoundError, match="is not an exported policy: expected policy.pt and config.json"):
        load_policy(tmp_path)
    out = export_policy(trained_model(freeze_encoder=True), tmp_path / "policy")
    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**config, "format": 99}))
    with pytest.raises(ValueError, match="has export format 99"):
        load_policy(out)
    (out / "config.json").write_text(json.dumps({**config, "policy_class": "os.system"}))
    with pytest.raises(ValueError, match="policy_class 'os.system' is not one of"):
        load_policy(out)
    (out / "config.json").write_text(json.dumps(config))
    # a pickle with code in it, where the tensors should be: torch.load(weights_only=True) refuses to run it
    with zipfile.ZipFile(out / "policy.pt") as zf:
        assert any(n.endswith("data.pkl") for n in zf.namelist())
    th.save({"weights": th.zeros(1), "code": print}, out / "policy.pt")
    with pytest.raises(ValueError, match="is not a tensor state dict that torch.load\\(weights_only=True\\) reads"):
        load_policy(out)
