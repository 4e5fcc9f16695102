"""``results.json`` names its files relative to its own folder, so a run copied elsewhere (or
committed) still points at its checkpoints, floor plans and dataset."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from uav_lerobot.cli_args import parse_config
from uav_lerobot.evaluation.cli import normalize_argv
from uav_lerobot.evaluation.config import EvalConfig, plan_evaluation
from uav_lerobot.evaluation.report import (
    EvaluationResult,
    recorded_path,
    relative_path,
    results_dict,
)

TINY = Path(__file__).resolve().parents[2] / "uav_lerobot/scenes/data/tiny.yaml"


def test_results_json_records_paths_relative_to_the_output_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    floor = tmp_path / "floors/tiny.yaml"
    floor.parent.mkdir()
    shutil.copy(TINY, floor)
    flags = [
        "--policy=random",
        f"--scenes={floor}",  # absolute
        "--starts=1",
        "--output_dir=runs/eval",  # relative to the working directory
        "--record_repo_id=local/rollouts",
        f"--record_root={tmp_path / 'data/rollouts'}",
    ]
    cfg = parse_config(EvalConfig, normalize_argv(flags), prog="uav-eval")
    doc = results_dict(EvaluationResult(plan=plan_evaluation(cfg), records=[]))
    config = doc["config"]
    assert config["output_dir"] == "."
    (scenes,) = [v for k, v in config.items() if k in ("scene", "scenes")]
    assert scenes == "../../floors/tiny.yaml"
    assert config["record_root"] == "../../data/rollouts"
    assert [p["path"] for p in doc["policies"]] == [None]
    assert "/" + tmp_path.name + "/" not in str(config)  # no absolute path left
    results = tmp_path / "runs/eval/results.json"
    assert recorded_path(results, config["record_root"]) == (tmp_path / "data/rollouts").resolve()
    assert recorded_path(results, scenes) == floor.resolve()


def test_relative_and_recorded_paths_round_trip(tmp_path: Path) -> None:
    folder = tmp_path / "out/eval"
    checkpoint = tmp_path / "train/checkpoints/last/pretrained_model"
    recorded = relative_path(str(checkpoint), folder)
    assert recorded == "../../train/checkpoints/last/pretrained_model"
    assert recorded_path(folder / "results.json", recorded) == checkpoint.resolve()
    # An absolute path an older results.json recorded still resolves to itself.
    assert recorded_path(folder / "results.json", str(checkpoint)) == checkpoint.resolve()
