"""The shield sweep (lab/shield_sweep.py, lab/sweep_shield.py): its grid,
the flags it gives uav-eval, the selection rule, and the script running the real uav-eval."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import draccus
import pytest
from hypothesis import given
from hypothesis import settings as hypothesis_settings
from hypothesis import strategies as st

from lab.shield_sweep import (
    ShieldSetting,
    SweepRun,
    check_scenes,
    collect,
    read_best,
    shield_grid,
    write_outputs,
)
from uav_lerobot.evaluation.cli import normalize_argv
from uav_lerobot.evaluation.config import EvalConfig, plan_evaluation
from uav_lerobot.evaluation.journal import JOURNAL
from uav_lerobot.evaluation.metrics import EpisodeRecord
from uav_lerobot.evaluation.report import recorded_path, write_episodes_csv

REPO = Path(__file__).resolve().parents[2]

settings = st.builds(
    ShieldSetting,
    margin=st.sampled_from([0.01, 0.05, 0.1, 0.2]),
    turn_steps=st.integers(0, 30),
    held_turn=st.sampled_from([0.0, 0.05, 0.15, 0.3]),
    turn_room=st.sampled_from([None, 0.0, 0.05, 0.1]),
)


def _parsed(setting: ShieldSetting) -> EvalConfig:
    args = ["--policy=random", "--scenes=tiny", *setting.eval_flags()]
    return draccus.parse(EvalConfig, args=normalize_argv(args))


@hypothesis_settings(deadline=None)  # each example plans an evaluation: slow on a busy machine
@given(settings)
def test_the_flags_of_a_setting_fly_exactly_that_shield(setting: ShieldSetting) -> None:
    cfg = _parsed(setting)
    shield = plan_evaluation(cfg).policies[0].shield
    assert shield is not None
    assert (shield.margin, shield.turn_steps, shield.held_turn, shield.turn_room) == (
        setting.margin,
        setting.turn_steps,
        setting.held_turn,
        setting.turn_room,
    )
    assert setting.matches(cfg.to_dict())


@hypothesis_settings(deadline=None)
@given(settings, settings)
def test_two_settings_share_a_label_only_when_they_are_equal(a, b) -> None:
    assert (a.label == b.label) == (a == b)
    assert a.matches(_parsed(b).to_dict()) == (a == b)


def test_the_label_names_every_threshold() -> None:
    assert ShieldSetting(0.1, 12, 0.15, 0.0).label == "m0.1_turn12_held0.15_room0"
    off = ShieldSetting(0.1, 12, 0.0, None)
    assert off.label == "m0.1_turn12_held0_roomoff"
    assert not any(f.startswith("--shield.turn_room") for f in off.eval_flags())


def test_a_value_that_g_would_round_is_written_in_full_and_still_matches_its_run() -> None:
    fine = ShieldSetting(0.1, 12, 0.1234567, 0.0)
    assert fine.label == "m0.1_turn12_held0.1234567_room0"
    assert fine.matches(_parsed(fine).to_dict())


def test_the_grid_is_the_product_of_the_values_in_order() -> None:
    grid = shield_grid("0.1", "6, 12", "0,0.15,0.15", "off,0")
    assert len(grid) == 8  # the repeated 0.15 counts once
    assert grid[0] == ShieldSetting(0.1, 6, 0.0, None)
    assert grid[1] == ShieldSetting(0.1, 6, 0.0, 0.0)
    assert grid[-1] == ShieldSetting(0.1, 12, 0.15, 0.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("0.1", "12", "", "off"), "--held_turns is empty"),
        (("0.1", "twelve", "0", "off"), "--turn_steps: 'twelve' is not a int"),
        (("0.1", "12", "0", "none"), "--turn_rooms: 'none' is not a float or 'off'"),
        (("-0.1", "12", "0", "off"), "--margins: -0.1 is negative"),
        (("0.1", "12", "off", "off"), "--held_turns: 'off' is not a float"),
    ],
)
def test_bad_grid_values_are_refused_by_name(args, message) -> None:
    with pytest.raises(ValueError, match=message):
        shield_grid(*args)


def test_the_test_floors_are_refused_unless_allowed() -> None:
    with pytest.raises(ValueError, match="test_B are test floors"):
        check_scenes(["gen:301", "test_B"], allow_test_scenes=False)
    check_scenes(["gen:301", "test_B"], allow_test_scenes=True)
    with pytest.raises(ValueError, match="empty"):
        check_scenes([], allow_test_scenes=False)


def _episode(start: int, success: bool, auc: float, collided: bool = False) -> EpisodeRecord:
    return EpisodeRecord(
        policy="p",
        scene="gen:301",
        start_index=start,
        start_pose=(2.0, 3.0, 0.5 * start),
        seed=7 + start,
        coverage=85.0 if success else 60.0,
        time_s=500.0 if success else 1500.0,
        collided=collided,
        success=success,
        steps=3000,
        episode_return=1.0,
        rooms_entered=3,
        termination="collision" if collided else "success" if success else "timeout",
        coverage_at={300.0: 40.0},
        auc=auc,
        shield_interventions=300,
    )


def _write(tmp_path: Path, setting: ShieldSetting, episodes: list[EpisodeRecord]) -> None:
    (tmp_path / setting.label).mkdir()
    write_episodes_csv(episodes, tmp_path / setting.label / "episodes.csv")


def test_the_best_has_the_most_successes_then_fewest_collisions_then_highest_auc(
    tmp_path: Path,
) -> None:
    a, b, c, d = shield_grid("0.1", "12", "0,0.15", "off,0")
    _write(tmp_path, a, [_episode(0, True, 50.0), _episode(1, False, 40.0)])
    _write(tmp_path, b, [_episode(0, True, 70.0), _episode(1, False, 30.0, collided=True)])
    _write(tmp_path, c, [_episode(0, False, 90.0), _episode(1, True, 45.0)])  # AUC 67.5
    _write(tmp_path, d, [_episode(0, False, 90.0), _episode(1, False, 90.0)])
    results = collect([a, b, c, d], tmp_path)
    assert [r.setting for r in results] == [c, a, b, d]
    assert results[0].versus_best is None
    versus_a = results[1].versus_best
    assert versus_a is not None
    assert (versus_a.gained, versus_a.lost) == ({"gen:301": 1}, {"gen:301": 1})
    assert versus_a.differences["auc"].mean == pytest.approx(45.0 - 67.5)
    assert results[0].shield_change_share == pytest.approx(10.0)
    with pytest.raises(FileNotFoundError, match="has not finished"):
        read_best(tmp_path)
    run = SweepRun(("--policy=random",), ("gen:301",), 2, 1500.0, 0, 1)
    write_outputs(results, run, tmp_path)
    assert read_best(tmp_path) == c  # what a later stage reads back is the chosen setting


def test_a_folder_holding_another_run_is_refused(tmp_path: Path) -> None:
    setting = ShieldSetting(0.1, 12, 0.15, 0.0)
    run = SweepRun(("--policy=random",), ("tiny",), 1, 20.0, 0, 1)
    out = tmp_path / setting.label
    assert not run.reusable(setting, out)
    config = _parsed(setting).to_dict() | {"starts": 1, "time_limit_s": 20.0}
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"config": config, "complete": True}))
    assert run.reusable(setting, out)
    other = SweepRun(("--policy=random",), ("tiny",), 2, 20.0, 0, 1)
    with pytest.raises(ValueError, match="its starts differ"):
        other.reusable(setting, out)
    with pytest.raises(ValueError, match="its shield differ"):
        run.reusable(ShieldSetting(0.1, 12, 0.15, None), out)


def test_a_setting_cut_off_goes_on_from_its_journal(tmp_path: Path) -> None:
    setting = ShieldSetting(0.1, 12, 0.15, 0.0)
    run = SweepRun(("--policy=random",), ("tiny",), 1, 20.0, 0, 1)
    out = tmp_path / setting.label
    assert "--resume=true" not in run.command(setting, out)
    out.mkdir()
    (out / JOURNAL).write_bytes(b"")
    assert run.command(setting, out)[-2:] == ["--resume=true", f"--output_dir={out}"]


def _sweep(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    script = REPO / "lab/sweep_shield.py"
    base = ["--policy=random", "--scenes=tiny", "--starts=1", "--time_limit_s=20", "--workers=1"]
    return subprocess.run(
        [sys.executable, str(script), *base, f"--output_dir={tmp_path}", *args],
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.mark.slow
def test_the_script_runs_uav_eval_per_setting_then_reuses_the_runs(tmp_path: Path) -> None:
    out = _sweep(tmp_path, "--held_turns=0,0.15", "--turn_rooms=0")
    assert out.returncode == 0, out.stderr
    for label in ("m0.1_turn12_held0_room0", "m0.1_turn12_held0.15_room0"):
        results = json.loads((tmp_path / label / "results.json").read_text())
        assert results["complete"] and results["config"]["shield"]["turn_room"] == 0.0
    best = json.loads((tmp_path / "best.json").read_text())
    assert best["label"] in out.stdout and best["n_episodes"] == 1
    assert "--shield.turn_room=0" in best["uav_eval_flags"]
    assert "(chosen)" in (tmp_path / "sweep.md").read_text()
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 3

    again = _sweep(tmp_path, "--held_turns=0,0.15", "--turn_rooms=0")
    assert again.returncode == 0 and again.stdout.count("reused") == 2
    assert json.loads((tmp_path / "best.json").read_text()) == best

    changed = _sweep(tmp_path, "--held_turns=0.15", "--turn_rooms=0", "--starts=2")
    assert changed.returncode == 2 and "its starts differ" in changed.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--scenes=test_A",), "test_A are test floors"),
        (("--policy_path=/nowhere",), "give one of --policy_path or --policy"),
        (("--starts=0",), "--starts and --workers must be >= 1"),
        (("--turn_rooms=maybe",), "'maybe' is not a float or 'off'"),
    ],
)
def test_the_script_exits_2_on_bad_flags(tmp_path: Path, args, message) -> None:
    out = _sweep(tmp_path, *args)
    assert out.returncode == 2 and message in out.stderr


@pytest.mark.parametrize(
    ("sweep", "grid", "chosen"),
    [
        ("seed2_bc_sac", [], "m0.1_turn12_held0.15_room0"),
        (
            "seed2_bc_sac_turn",
            ["--turn_steps=0,6,12,24", "--held_turns=0.15", "--turn_rooms=0"],
            "m0.1_turn24_held0.15_room0",
        ),
    ],
)
def test_the_script_rebuilds_the_published_sweeps_from_their_runs(
    tmp_path: Path, sweep: str, grid: list[str], chosen: str
) -> None:
    published = REPO / "docs/results/shield_validation" / sweep
    shutil.copytree(published, tmp_path, dirs_exist_ok=True)
    for name in ("sweep.md", "sweep.csv", "best.json"):
        (tmp_path / name).unlink()
    # The checkpoint the runs recorded, relative to their folders (not read when reused).
    recorded = json.loads((tmp_path / chosen / "results.json").read_text())["config"]["policy"]
    checkpoint = recorded_path(tmp_path / chosen / "results.json", recorded["path"])
    out = subprocess.run(
        [
            sys.executable,
            str(REPO / "lab/sweep_shield.py"),
            f"--policy_path={checkpoint}",
            *grid,
            f"--output_dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert "$ " not in out.stdout  # every setting reused, no uav-eval run
    for name in ("sweep.md", "sweep.csv", "best.json"):
        assert (tmp_path / name).read_text() == (published / name).read_text()
    assert json.loads((tmp_path / "best.json").read_text())["label"] == chosen
