"""scripts/reproduce.py: trajectory subsets, and (slow) every stage end to end, then cached."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from uav_lerobot.data.provenance import write_sidecar
from uav_lerobot.experiments.reproduce import PRESETS, ReproduceConfig, Reproduction, main


def test_trajectory_subsets_go_round_robin_over_scenes_and_keep_augmented_copies(
    tmp_path: Path,
) -> None:
    repro = Reproduction(ReproduceConfig(output_dir=tmp_path, preset="quick"))
    scenes = ["train_1"] * 3 + ["train_2"] * 2 + ["train_3"] * 2
    write_sidecar(repro.expert_root, {i: {"scene": s} for i, s in enumerate(scenes)})
    # The augmented set: each source episode, then its mirror image, in source order.
    augmented = {}
    for i in range(len(scenes)):
        augmented[2 * i] = {"source_episode": i, "augmentation": "none"}
        augmented[2 * i + 1] = {"source_episode": i, "augmentation": "flip"}
    write_sidecar(repro.augmented_root, augmented)
    # Round robin: train_1 #0, train_2 #3, train_3 #5, train_1 #1, ...
    assert repro.trajectory_subset(3) == [0, 1, 6, 7, 10, 11]
    assert repro.trajectory_subset(4) == [0, 1, 2, 3, 6, 7, 10, 11]
    assert len(repro.trajectory_subset(7)) == 14
    with pytest.raises(ValueError, match="recorded 7"):
        repro.trajectory_subset(8)


def test_the_laptop_preset_is_the_full_protocol_on_fewer_starts_and_rl_steps() -> None:
    full, laptop = PRESETS["full"], PRESETS["laptop"]
    assert replace(full, eval_starts=10, rl_steps=100_000) == laptop
    assert ReproduceConfig(preset="laptop").preset == "laptop"


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="preset"):
        ReproduceConfig(preset="huge")
    with pytest.raises(ValueError, match="unknown stage"):
        ReproduceConfig(stages="data,fly")
    assert ReproduceConfig(stages="report,data").stage_list == ["data", "report"]


@pytest.mark.slow
def test_quick_reproduction_runs_every_stage_then_skips_them(tmp_path: Path, capsys) -> None:
    out = tmp_path / "repro"
    assert main(["--preset=quick", f"--output_dir={out}", "--workers=1"]) == 0
    first = capsys.readouterr().out
    assert first.count("$ ") >= 10  # every CLI printed before it ran
    times = json.loads((out / "stage_times.json").read_text())
    assert list(times) == ["data", "ablation", "trajectories", "rl", "report"]
    report = (out / "report" / "report.md").read_text()
    for heading in ("## Ablation", "## Trajectories", "## RL", "## Stage wall times"):
        assert heading in report
    assert "python scripts/reproduce.py --preset=quick --stages=data,ablation" in report
    assert "Preset `quick`; evaluation starts per test scene: 1." in report
    for row in (
        "| O1 | tiny |",
        "| O4 | tiny |",
        "| 1 | tiny |",
        "| 2 | tiny |",
        "| frontier | tiny |",
        "| BC | tiny |",
        "| SAC | tiny |",
        "| BC+SAC | tiny |",
    ):
        assert row in report, row
    for png in ("ablation_coverage.png", "trajectories_coverage.png", "rl_coverage.png"):
        assert (out / "report" / png).stat().st_size > 5_000
    assert (out / "rl" / "learning_curves.png").stat().st_size > 10_000
    # The ablation's O4 run at 2 trajectories is the trajectory study's n=2 run: trained once.
    assert sorted(p.name for p in (out / "bc").iterdir()) == ["O1_n02", "O4_n01", "O4_n02"]

    assert main(["--preset=quick", f"--output_dir={out}", "--workers=1"]) == 0
    assert "$ " not in capsys.readouterr().out  # everything cached: no CLI ran again
