"""benchmarks/ab/seeds.sh: the commands of the A/B protocol, printed with DRY=1 in a copy of the layout it expects."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def layout(tmp_path):
    """The script and one config at the paths it expects, in a tree of their own (it works from the repository root)."""
    (tmp_path / "benchmarks" / "ab").mkdir(parents=True)
    shutil.copy(ROOT / "benchmarks" / "ab" / "seeds.sh", tmp_path / "benchmarks" / "ab" / "seeds.sh")
    (tmp_path / "a.yml").write_text("InfoNav/SynthHouse-v0: {}\n")
    return tmp_path


def _dry(layout: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    script = layout / "benchmarks" / "ab" / "seeds.sh"
    return subprocess.run(["bash", str(script), *args], capture_output=True, text=True, env={**os.environ, "DRY": "1", **env})


def test_f_is_pretrained_on_the_default_houses_and_each_config_trains_on_it(layout):
    done = _dry(layout, "3", "a=a.yml")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "sb3-infonav pretrain --out runs/f3/encoder.pt --train-houses 40 --epochs 16 --seed 3" in lines[1]
    assert "sb3-infonav train --config a.yml --out runs/a_s3 --seed 3 --encoder runs/f3/encoder.pt" in lines
    evaluate = "sb3-infonav evaluate runs/a_s3/best_model.zip --split test --targets novel"
    assert f"{evaluate} --out runs/eval/a_s3/test_novel" in lines


def test_train_houses_pretrains_f_on_those_houses_in_a_directory_of_its_own(layout):
    done = _dry(layout, "3", "a=a.yml", TRAIN_HOUSES="8")
    assert done.returncode == 0, done.stderr
    assert "sb3-infonav pretrain --out runs/f3_h8/encoder.pt --train-houses 8 --epochs 16 --seed 3" in done.stdout
    assert "--seed 3 --encoder runs/f3_h8/encoder.pt" in done.stdout
    assert "runs/f3/" not in done.stdout


def test_an_existing_f_is_reused(layout):
    (layout / "runs" / "f3_h8").mkdir(parents=True)
    for name in ("encoder.pt", "encoder.pt.json"):
        (layout / "runs" / "f3_h8" / name).write_bytes(b"")
    done = _dry(layout, "3", "a=a.yml", TRAIN_HOUSES="8")
    assert done.returncode == 0, done.stderr
    assert "pretrain" not in done.stdout and "--encoder runs/f3_h8/encoder.pt" in done.stdout


def test_a_pair_without_an_existing_config_is_refused_by_name(layout):
    done = _dry(layout, "3", "a=missing.yml")
    assert done.returncode == 2 and "a=missing.yml: expected NAME=CONFIG" in done.stderr and not done.stdout
