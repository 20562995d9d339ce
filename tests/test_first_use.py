"""First use of InfoNav/SynthHouse-v0 from every kind of caller, each in a fresh process on an empty data directory.

Building the dataset inside ``gym.make`` must never make the caller's module the entry of worker
processes: an unguarded script, ``python -c``, a Jupyter kernel, SubprocVecEnv workers and pytest
all finish, within a timeout that turns a hang into a failure.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from sb3_infonav.scenes.synthhouse.dataset import DEFINITION_ENV, read_manifest

# A three-house definition, so that each caller's first use renders houses in worker processes in seconds.
TINY_DEFINITION = {
    "seed": 7,
    "categories": {"kitchen": 0},
    "houses_per_category": 3,
    "splits": {"train": [1, 2], "val": [3, 3]},
    "goal_classes": {"kitchen": {"known": ["Fridge", "Microwave", "Toaster", "Sink"], "novel": ["Cabinet"]}},
}

FIRST_USE = """\
import gymnasium as gym
import sb3_infonav
env = gym.make("InfoNav/SynthHouse-v0", split="train")
obs, info = env.reset(seed=0)
print("TASK", info["task"]["scene"], obs["view_0"].shape)
"""

TIMEOUT = 600  # seconds; the tiny dataset takes about 5, the default one about 25-60 on 2 idle cores, 6 min on busy ones


def _env(tmp_path: Path, tiny: bool = True) -> dict[str, str]:
    env = dict(os.environ)
    env["SB3_INFONAV_DATA"] = str(tmp_path / "data")
    env.pop(DEFINITION_ENV, None)
    if tiny:
        defn = tmp_path / "tiny.json"
        defn.write_text(json.dumps(TINY_DEFINITION))
        env[DEFINITION_ENV] = str(defn)
    return env


def _run(args: list[str], tmp_path: Path, env: dict[str, str], timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    try:
        proc = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"{args[:3]} hung for {timeout} s on first use; output so far:\n{e.stdout}\n{e.stderr}")
    assert proc.returncode == 0, f"{args[:3]} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc


def _dataset_dirs(tmp_path: Path) -> list[Path]:
    root = tmp_path / "data" / "synthhouse"
    return sorted(p for p in root.iterdir() if not p.name.startswith("."))


def _assert_built_once(tmp_path: Path, houses: int) -> None:
    dirs = _dataset_dirs(tmp_path)
    assert len(dirs) == 1
    manifest = read_manifest(dirs[0])
    assert manifest is not None and len(manifest["houses"]) == houses
    leftovers = [p.name for p in dirs[0].parent.iterdir() if ".tmp-" in p.name or ".old-" in p.name]
    assert not leftovers


def test_unguarded_script_builds_the_default_dataset(tmp_path):
    # the exact case: a plain file with no __main__ guard, the default 48-house dataset
    script = tmp_path / "demo.py"
    script.write_text(FIRST_USE)
    proc = _run([sys.executable, str(script)], tmp_path, _env(tmp_path, tiny=False))
    assert "TASK SynthHouse" in proc.stdout
    _assert_built_once(tmp_path, 48)


def test_python_dash_c(tmp_path):
    proc = _run([sys.executable, "-c", FIRST_USE], tmp_path, _env(tmp_path))
    assert "TASK SynthHouse" in proc.stdout
    _assert_built_once(tmp_path, 3)


def test_pytest_caller(tmp_path):
    test_file = tmp_path / "test_user.py"
    test_file.write_text("def test_first_use():\n" + textwrap.indent(FIRST_USE, "    "))
    proc = _run(
        [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", str(test_file)], tmp_path, _env(tmp_path)
    )
    assert "1 passed" in proc.stdout and "TASK SynthHouse" in proc.stdout
    _assert_built_once(tmp_path, 3)


def test_subproc_vec_env_workers_build_once_and_the_others_wait(tmp_path):
    # SB3 asks for a __main__ guard around SubprocVecEnv itself; the workers each call gym.make at once
    script = tmp_path / "vec.py"
    script.write_text(
        textwrap.dedent(
            """\
            from stable_baselines3.common.env_util import make_vec_env
            from stable_baselines3.common.vec_env import SubprocVecEnv
            import sb3_infonav

            if __name__ == "__main__":
                kwargs = dict(split="train")
                venv = make_vec_env("InfoNav/SynthHouse-v0", n_envs=3, vec_env_cls=SubprocVecEnv, env_kwargs=kwargs)
                obs = venv.reset()
                print("OBS", obs["view_0"].shape)
                venv.close()
            """
        )
    )
    proc = _run([sys.executable, str(script)], tmp_path, _env(tmp_path))
    assert "OBS (3, 64, 64, 3)" in proc.stdout
    assert "waiting for process" in proc.stderr  # the workers that did not build said why they waited
    _assert_built_once(tmp_path, 3)


def test_jupyter_kernel(tmp_path):
    pytest.importorskip("ipykernel")
    manager = pytest.importorskip("jupyter_client.manager")
    env = _env(tmp_path)
    km, kc = manager.start_new_kernel(kernel_name="python3", env=env, cwd=str(tmp_path))
    outputs: list[str] = []

    def collect(msg):
        if msg["msg_type"] == "stream":
            outputs.append(msg["content"]["text"])
        elif msg["msg_type"] == "error":
            outputs.append("\n".join(msg["content"]["traceback"]))

    try:
        reply = kc.execute_interactive(FIRST_USE, timeout=TIMEOUT, output_hook=collect)
    except TimeoutError:
        pytest.fail(f"the Jupyter kernel hung on first use; output so far: {''.join(outputs)}")
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    assert reply["content"]["status"] == "ok", "".join(outputs)
    assert "TASK SynthHouse" in "".join(outputs)
    _assert_built_once(tmp_path, 3)


# generate_dataset with its progress bar, made inside the lock, held until a file "go" appears: the tiny dataset
# builds faster than a second interpreter imports torch, so without the hold the second may find it done
HELD_BUILD = f"""
import pathlib, time, tqdm.auto
real = tqdm.auto.tqdm
def held(*args, **kwargs):
    deadline = time.monotonic() + {TIMEOUT}
    while not pathlib.Path("go").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return real(*args, **kwargs)
tqdm.auto.tqdm = held
"""


def _start_builder(tmp_path: Path, env: dict[str, str], workers: int = 1, hold: bool = False) -> subprocess.Popen[str]:
    code = f"from sb3_infonav.scenes.synthhouse.dataset import generate_dataset; generate_dataset(workers={workers})"
    code = HELD_BUILD + code if hold else code
    return subprocess.Popen(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for_lock_holder(tmp_path: Path, proc: subprocess.Popen[str], timeout: float = 60) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        locks = list((tmp_path / "data" / "synthhouse").glob(".*.lock")) if (tmp_path / "data" / "synthhouse").is_dir() else []
        if locks and f"process {proc.pid}" in locks[0].read_text():
            return locks[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    pytest.fail("the builder never took the lock")


def test_a_second_process_waits_saying_for_whom(tmp_path):
    env = _env(tmp_path)
    first = _start_builder(tmp_path, env, hold=True)
    err = tmp_path / "second.err"
    try:
        _wait_for_lock_holder(tmp_path, first)
        with open(err, "w") as fh:
            second = subprocess.Popen(
                [sys.executable, "-c", FIRST_USE], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=fh, text=True
            )
            deadline = time.monotonic() + TIMEOUT
            while "waiting for process" not in err.read_text() and second.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            (tmp_path / "go").touch()  # the builder goes on
            stdout, _ = second.communicate(timeout=TIMEOUT)
    finally:
        (tmp_path / "go").touch()
        first.communicate(timeout=TIMEOUT)
    assert first.returncode == 0 and second.returncode == 0, err.read_text()
    assert f"waiting for process {first.pid}" in err.read_text() and "TASK SynthHouse" in stdout
    _assert_built_once(tmp_path, 3)


def test_a_killed_builder_blocks_no_one(tmp_path):
    env = _env(tmp_path)
    builder = _start_builder(tmp_path, env, workers=2)
    _wait_for_lock_holder(tmp_path, builder)
    time.sleep(1.0)  # let its workers start rendering
    builder.send_signal(signal.SIGKILL)
    builder.wait()
    root = tmp_path / "data" / "synthhouse"
    assert [p for p in root.iterdir() if ".tmp-" in p.name], "the killed builder should have left its temporary directory"
    assert not _dataset_dirs(tmp_path)  # no half-written dataset under the real name
    # its workers end at the end of their stdin; the next caller takes the free lock and cleans up
    proc = _run([sys.executable, "-c", FIRST_USE], tmp_path, env, timeout=120)
    assert "waiting" not in proc.stderr and "TASK SynthHouse" in proc.stdout
    _assert_built_once(tmp_path, 3)


@pytest.mark.slow
def test_readme_python_example_runs_as_a_file(tmp_path):
    # the README's Python API block, saved as a plain file exactly as written, on an empty data directory
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("## Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    script = tmp_path / "example.py"
    script.write_text(block)
    _run([sys.executable, str(script)], tmp_path, _env(tmp_path, tiny=False), timeout=3600)
    assert (tmp_path / "infonav.zip").is_file()
