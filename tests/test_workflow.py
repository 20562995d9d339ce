"""The training workflow: sb3-infonav train / zoo, run directories, resume, curriculum, the shipped zoo configs."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_infonav._data import zoo_configs_dir
from sb3_infonav.callbacks import SceneCurriculum
from sb3_infonav.cli import main
from sb3_infonav.cli.train import check_run, parse_policy_kwargs, resolve_config_path
from sb3_infonav.envs import GraphNavEnv
from sb3_infonav.infonav_a2c import TABLE_I, InfoNavA2C
from sb3_infonav.scenes import make_test_scene

TINY = ["--env", "InfoNav/TestHouse-v0", "--n-envs", "2", "--no-progress", "--eval-episodes", "2"]


class InterruptAt(BaseCallback):
    """Raises KeyboardInterrupt at a given step, as Ctrl-C would."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_train_writes_a_run_directory(tmp_path):
    out = tmp_path / "run"
    args = [*TINY, "--timesteps", "40", "--eval-freq", "20", "--checkpoint-freq", "20", "--out", str(out)]
    assert main(["train", *args]) == 0
    config = yaml.safe_load((out / "config.yml").read_text())
    assert config["env"] == "InfoNav/TestHouse-v0" and config["n_timesteps"] == 40 and config["n_envs"] == 2
    assert config["hyperparams"]["ce_coef"] == 1.0 and config["config_file"].endswith("infonav_a2c.yml")
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["model_20_steps.zip", "model_40_steps.zip"]
    evaluations = json.loads((out / "evaluations.json").read_text())
    assert [e["timesteps"] for e in evaluations] == [20, 40]
    assert (out / "best_model.zip").is_file()
    assert list((out / "tb").rglob("events.out.tfevents.*"))
    model = InfoNavA2C.load(out / "final_model.zip")
    assert model.num_timesteps == 40 and model.ce_coef == 1.0


def test_ctrl_c_saves_a_model_that_resumes(tmp_path, monkeypatch):
    import sb3_infonav.cli.train as cli_train

    real = cli_train.make_callbacks
    monkeypatch.setattr(cli_train, "make_callbacks", lambda spec: [*real(spec), InterruptAt(20)])
    out = tmp_path / "run"
    args = [*TINY, "--timesteps", "60", "--eval-freq", "0", "--out", str(out)]
    assert main(["train", *args]) == 130
    assert json.loads((out / "train_summary.json").read_text())["interrupted"] is True
    assert InfoNavA2C.load(out / "final_model.zip").num_timesteps == 20
    monkeypatch.setattr(cli_train, "make_callbacks", real)
    assert main(["train", "--resume", str(out), "--no-progress"]) == 0
    assert InfoNavA2C.load(out / "final_model.zip").num_timesteps == 60


def test_train_errors_name_the_input(tmp_path):
    # the command line turns these into one line on stderr (SystemExit); the functions raise them as such
    with pytest.raises(SystemExit, match="config nope.yml not found"):
        main(["train", "--config", "nope.yml", "--out", str(tmp_path)])
    with pytest.raises(FileNotFoundError, match="config nope.yml not found"):
        resolve_config_path("nope.yml")
    bad = tmp_path / "c.yml"
    bad.write_text("SomeOther-v0: {n_envs: 1}\n")
    with pytest.raises(SystemExit, match="no section for env 'InfoNav/TestHouse-v0'"):
        main(["train", *TINY, "--config", str(bad), "--out", str(tmp_path / "r")])
    with pytest.raises(SystemExit, match="no config.yml"):
        main(["train", "--resume", str(tmp_path)])
    with pytest.raises(ValueError, match="policy_kwargs"):
        parse_policy_kwargs("dict(a=")


# the zoo config of each Table I row
TABLE_I_CONFIGS = {
    "infonav_a2c.yml": "Ours",
    "ours_noval.yml": "Ours-NoVal",
    "ours_froview.yml": "Ours-FroView",
    "ours_nogen.yml": "Ours-NoGen",
    "ours_vallinagen.yml": "Ours-VallinaGen",
    "td_a3c.yml": "TD-A3C",
    "td_a3c_bc.yml": "TD-A3C(BC)",
    "gated_lstm_a3c_bc.yml": "Gated-LSTM-A3C(BC)",
}


def test_zoo_configs_are_the_table_i_rows():
    for name, row in TABLE_I_CONFIGS.items():
        for env_id, hp in yaml.safe_load(resolve_config_path(name).read_text()).items():
            assert hp["n_steps"] == 10 and hp["gae_lambda"] == 1.0, (name, env_id)
            # the paper's learning rate, but for the CPU budget of the embedded dataset
            assert hp["learning_rate"] == (5e-4 if env_id == "InfoNav/SynthHouse-v0" else 1e-4), (name, env_id)
            for key, value in TABLE_I[row].items():
                if key == "policy_kwargs":  # the row's switches; widths may be added
                    assert value.items() <= parse_policy_kwargs(hp.get(key)).items(), (name, env_id)
                else:
                    assert hp.get(key) == value, (name, env_id, key)
    assert (zoo_configs_dir() / "gated_lstm_a3c.yml").is_file()


def test_synthhouse_table_i_rows_differ_from_ours_only_by_their_change():
    # a row trained with another budget, f or optimizer would compare more than its one switch
    def section(name):
        return yaml.safe_load(resolve_config_path(name).read_text())["InfoNav/SynthHouse-v0"]

    ours = section("infonav_a2c.yml")
    ours_kwargs = parse_policy_kwargs(ours["policy_kwargs"])
    # what a row may change besides its TABLE_I keys: TD-A3C has no labels, so nothing to replay or see
    # the recurrent row trains without replay, as the paper's rows do, and gates each view by the goal in place of a fusion
    also = {
        "td_a3c.yml": {"visibility_coef": 0.0, "replay_size": 0, "replay_steps": 0},
        "gated_lstm_a3c_bc.yml": {"replay_size": 0, "replay_steps": 0},
    }
    for name, row in TABLE_I_CONFIGS.items():
        if row == "Ours":
            continue
        hp, change = section(name), {**TABLE_I[row], **also.get(name, {})}
        kwargs = parse_policy_kwargs(hp.pop("policy_kwargs"))
        expected_kwargs = {**ours_kwargs, **change.get("policy_kwargs", {})}
        if hp["policy"] in ("TDA3CPolicy", "GatedLSTMPolicy"):
            expected_kwargs.pop("latent_dim")  # no latent without the imagination module
        if hp["policy"] == "GatedLSTMPolicy":
            expected_kwargs.pop("fusion")
            expected_kwargs.update(controller_arch=(256,), lstm_hidden_size=256)
        assert kwargs == expected_kwargs, name
        expected = {k: v for k, v in ours.items() if k != "policy_kwargs"}
        expected.update({k: v for k, v in change.items() if k != "policy_kwargs"})
        if hp["policy"] == "GatedLSTMPolicy":
            expected.pop("replay_batch_size")  # nothing to replay
        assert hp == expected, name


def test_every_benchmark_config_passes_the_checks_training_makes():
    # the results' configs are rerun by their commands long after they were written: a key renamed since, or a
    # policy kwarg no longer taken, must show here and not an hour into a rerun
    configs = sorted((Path(__file__).parents[1] / "benchmarks" / "ab").glob("*.yml"))
    assert len(configs) > 50
    for path in configs:
        text = path.read_text()
        named = re.search(r"--algo (\w+)", text)
        algo = named.group(1) if named else "infonav_a2c"
        for env, section in yaml.safe_load(text).items():
            check_run({"env": env, "algo": algo, "config_file": str(path), "hyperparams": dict(section)})


def test_the_long_synthhouse_config_is_the_measured_80_house_default_for_more_steps():
    # its results compare budgets: any other difference would confound them; it keeps the 80 houses it was measured
    # on, and differs from today's default only by them and its steps
    def section(path):
        return yaml.safe_load(Path(path).read_text())["InfoNav/SynthHouse-v0"]

    repo = Path(__file__).resolve().parents[1]
    long, ours = section(resolve_config_path("infonav_a2c_long.yml")), section(resolve_config_path("infonav_a2c.yml"))
    measured = section(repo / "benchmarks" / "ab" / "default_dropout04_houses20.yml")
    assert ours["env_kwargs"] == {"train_houses": 40}  # 160 training houses, twice the paper's count
    assert long["env_kwargs"] == measured["env_kwargs"] == {"train_houses": 20}  # the paper's count, 80 houses
    assert (long.pop("n_timesteps"), measured.pop("n_timesteps"), ours.pop("n_timesteps")) == (500_000, 250_000, 250_000)
    assert long == measured
    long.pop("env_kwargs"), ours.pop("env_kwargs")
    assert long == ours


def test_zoo_optimize_samples_the_regularizer_weights(tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("optuna")
    conf = Path(zoo_configs_dir()) / "infonav_a2c.yml"
    zoo = ["--algo", "infonav_a2c", "--env", "InfoNav/TestHouse-v0", "--conf-file", str(conf), "--gym-packages", "sb3_infonav"]
    opt = ["-optimize", "--n-trials", "1", "--n-jobs", "1", "--sampler", "random", "--pruner", "none"]
    main(["zoo", "train", *zoo, "-n", "40", "-f", str(tmp_path), *opt, "--eval-episodes", "1", "--n-evaluations", "1"])
    out = capsys.readouterr().out
    assert "Number of finished trials:  1" in out
    for name in ("ce_coef", "recon_coef", "kl_coef", "vf_coef", "learning_rate"):
        assert f"{name}:" in out


def test_zoo_train_saves_a_model_that_evaluate_reads(tmp_path):
    pytest.importorskip("rl_zoo3")
    conf = Path(zoo_configs_dir()) / "infonav_a2c.yml"
    zoo = ["--algo", "infonav_a2c", "--env", "InfoNav/TestHouse-v0", "--conf-file", str(conf), "--gym-packages", "sb3_infonav"]
    assert main(["zoo", "train", *zoo, "-n", "60", "-f", str(tmp_path), "--eval-freq", "-1", "--log-interval", "-1"]) in (
        0,
        None,
    )
    (model,) = tmp_path.rglob("InfoNav-TestHouse-v0.zip")
    out = tmp_path / "eval"
    assert main(["evaluate", str(model), "--env", "InfoNav/TestHouse-v0", "--episodes", "3", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["summary"]["n_episodes"] == 3 and metrics["config"]["algo"] == "infonav_a2c"


def test_curriculum_adds_one_category_per_stage():
    scenes = [make_test_scene(8, name=c, category=c) for c in ("kitchen", "living_room", "bedroom")]
    goals = {c: {"known": ["Fridge"], "novel": []} for c in ("kitchen", "living_room", "bedroom")}
    env = DummyVecEnv([lambda: GraphNavEnv(scenes, goal_classes=goals)] * 2)
    model = InfoNavA2C("MultiInputPolicy", env, n_steps=5, policy_kwargs=dict(state_dim=32, latent_dim=16))
    seen: list[set] = []

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % 10 == 0:
                seen.append({e.unwrapped._sampled_scenes.__len__() for e in self.training_env.envs})
            return True

    curriculum = SceneCurriculum(["kitchen", "living_room", "bedroom"], stage_timesteps=[20, 20], verbose=0)
    model.learn(60, callback=[curriculum, Record()])
    assert [s.pop() for s in seen] == [1, 2, 2, 3, 3, 3]
    with pytest.raises(ValueError, match="stage_timesteps"):
        SceneCurriculum(["a", "b", "c"], stage_timesteps=[5])
    assert np.all([curriculum.stage_at(t) for t in (0, 19, 20, 40, 1000)] == np.array([0, 0, 1, 2, 2]))


def test_the_paper_configuration_is_the_papers():
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_infonav.cli.train import ZOO_KEYS, load_section

    hp = load_section(resolve_config_path("infonav_a2c_paper.yml"), "InfoNav/THOR-v0")
    assert hp["learning_rate"] == 1e-4 and hp["use_rms_prop"] and hp["ce_target"] == "oracle_action"
    assert (hp["ce_coef"], hp["recon_coef"], hp["kl_coef"], hp["vf_coef"]) == (1.0, 0.01, 1e-4, 0.5)
    assert "pretrain_encoder" not in hp and "visibility_coef" not in hp
    kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    kwargs["policy_kwargs"] = parse_policy_kwargs(kwargs["policy_kwargs"])
    env = make_vec_env("InfoNav/TestHouse-v0", n_envs=1, env_kwargs=hp["env_kwargs"])
    model = InfoNavA2C("MultiInputPolicy", env, device="cpu", **kwargs)
    policy = model.policy
    assert policy.observation_space["view_0"].shape == (3, 300, 300)
    assert (policy.state_dim, policy.latent_dim, policy.controller_arch) == (512, 512, (1024, 512, 256))
    assert len([m for m in policy.features_extractor.f.convs if isinstance(m, __import__("torch").nn.Conv2d)]) == 7
    assert isinstance(policy.optimizer, __import__("torch").optim.RMSprop)
    action, _ = model.predict(env.reset())
    assert action.shape == (1,)
