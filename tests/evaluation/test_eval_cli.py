"""``uav-eval`` flags: spelling, validation and error messages."""

import subprocess
import sys

import pytest

from uav_lerobot.cli_args import parse_config
from uav_lerobot.evaluation.cli import main, normalize_argv
from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, plan_evaluation
from uav_lerobot.evaluation.policies import RandomPilot, make_pilot_factory
from uav_lerobot.experts.shield import GUARD_MARGIN, ShieldConfig

CLI = [sys.executable, "-m", "uav_lerobot.evaluation.cli"]


def test_normalize_argv_accepts_dashes_shorthand_and_repeats():
    argv = [
        "--policy=frontier,random",
        "--time-limit-s=30",
        "--policy.path=a/pretrained_model",
        "--policy.path",
        "b",
        "--output-dir",
        "out",
        "--help",
    ]
    assert normalize_argv(argv) == [
        "--time_limit_s=30",
        "--output_dir=out",
        "--help",
        "--policy.name=frontier,random",
        "--policy.path=a/pretrained_model,b",
    ]


def _error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    assert main(list(args)) == 2
    return capsys.readouterr().err


def test_unknown_scene_is_reported(capsys, tmp_path):
    err = _error(capsys, "--policy=random", "--scenes=test_Z", f"--output-dir={tmp_path}")
    assert "unknown scene 'test_Z'" in err and "test_A" in err


def test_unknown_policy_is_reported(capsys, tmp_path):
    err = _error(capsys, "--policy=ppo", "--scenes=tiny", f"--output-dir={tmp_path}")
    assert "unknown policy 'ppo'" in err and "frontier, window_frontier, smooth, random" in err


@pytest.mark.parametrize("starts", ["0", "9", "-3"])
def test_bad_starts_are_reported(capsys, tmp_path, starts):
    err = _error(capsys, "--policy=random", "--scenes=tiny", f"--starts={starts}")
    assert f"--starts must be between 1 and 8 for scene 'tiny', got {starts}" in err


def test_other_bad_flags_are_reported(capsys, tmp_path):
    assert "--workers must be >= 1" in _error(capsys, "--policy=random", "--workers=0")
    assert "--time_limit_s must be > 0" in _error(capsys, "--policy=random", "--time-limit-s=0")
    assert "--controller must be one of" in _error(capsys, "--policy=random", "--controller=x")
    assert "unknown observation set" in _error(capsys, "--policy=random", "--observations=O9")
    assert "unknown frontier mode" in _error(capsys, "--frontier-mode=fast")
    assert "--shield.margin must be >= 0" in _error(
        capsys, "--policy=random", "--shield.margin=-0.1"
    )
    assert "--shield.turn_steps must be >= 0" in _error(
        capsys, "--policy=random", "--shield.margin=0.1", "--shield.turn_steps=-1"
    )
    assert "--shield.held_turn must be in [0, 1)" in _error(
        capsys, "--policy=random", "--shield.margin=0.1", "--shield.held_turn=1"
    )
    assert "--shield.turn_room must be >= 0" in _error(
        capsys, "--policy=random", "--shield.margin=0.1", "--shield.turn_room=-0.1"
    )
    for flag in ("--shield.turn_steps=12", "--shield.held_turn=0.1", "--shield.turn_room=0.1"):
        assert "give --shield.margin too" in _error(capsys, "--policy=random", flag)
    missing = tmp_path / "nope"
    assert "is not a directory" in _error(capsys, f"--policy.path={missing}")


def test_an_output_dir_yaml_would_read_as_a_number_is_kept(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative "0123" is octal 83 to YAML
    args = ["--policy=random", "--scenes=tiny", "--starts=1", "--time-limit-s=1", "--workers=1"]
    assert main([*args, "--output-dir=0123", "--progress=false"]) == 0
    assert (tmp_path / "0123/results.json").is_file() and not (tmp_path / "83").exists()


def test_plan_defaults_to_frontier_on_all_starts_of_the_test_scenes(tmp_path):
    plan = plan_evaluation(EvalConfig(output_dir=str(tmp_path)))
    assert [p.name for p in plan.policies] == ["frontier"]
    assert plan.scenes == ("test_A", "test_B", "test_C")
    assert all(v == tuple(range(60)) for v in plan.starts.values())
    assert plan.coverage_times == (60.0, 300.0, 600.0, 900.0, 1500.0)
    assert len(plan.jobs) == 180
    assert plan.policies[0].observations == ("occupancy", "depth_line", "semantic_line")


def test_plan_spreads_fewer_starts_and_labels_policies(tmp_path):
    cfg = EvalConfig(
        policy=PolicyArgs(name="random,frontier"),
        scene="test_B",
        starts=4,
        frontier_mode="challenging",
        observations="O1",
        output_dir=str(tmp_path),
    )
    plan = plan_evaluation(cfg)
    assert plan.starts == {"test_B": (0, 20, 39, 59)}
    assert [p.name for p in plan.policies] == ["random", "frontier_challenging"]
    assert plan.policies[0].observations == ("occupancy", "depth_line")
    assert plan.jobs[0].policy_index == 0 and plan.jobs[-1].policy_index == 1


def test_the_hull_reaches_the_workers(tmp_path):
    cfg = EvalConfig(policy=PolicyArgs(name="random"), hull="cylinder", output_dir=str(tmp_path))
    assert plan_evaluation(cfg).run_settings().hull == "cylinder"
    assert EvalConfig().hull == "box"


def test_shield_wraps_every_policy_and_marks_its_label(tmp_path):
    cfg = EvalConfig(
        policy=PolicyArgs(name="random,window_frontier"),
        scene="test_A",
        starts=2,
        shield=ShieldConfig(margin=GUARD_MARGIN),
        output_dir=str(tmp_path),
    )
    plan = plan_evaluation(cfg)
    assert [p.name for p in plan.policies] == ["random+shield", "window_frontier+shield"]
    assert all(p.shield for p in plan.policies)


def test_the_shield_options_reach_the_shield_and_the_label(tmp_path):
    args = ["--policy=random", "--scene=tiny", "--starts=1", f"--output-dir={tmp_path}"]
    cases = [
        ([], "random+shield_m0.1", ShieldConfig(margin=0.1)),
        (["--shield.margin=0.01"], "random+shield", ShieldConfig(margin=GUARD_MARGIN)),
        (["--shield.turn_steps=12"], "random+shield_m0.1_turn12", ShieldConfig(0.1, 12)),
        (
            ["--shield.turn-steps=12", "--shield.held-turn=0.15"],
            "random+shield_m0.1_turn12_held0.15",
            ShieldConfig(margin=0.1, turn_steps=12, held_turn=0.15),
        ),
        (
            ["--shield.turn_steps=12", "--shield.turn_room=0.05"],
            "random+shield_m0.1_turn12_room0.05",
            ShieldConfig(margin=0.1, turn_steps=12, turn_room=0.05),
        ),
    ]
    for options, label, shield in cases:
        argv = normalize_argv([*args, "--shield.margin=0.1", *options])
        (spec,) = plan_evaluation(parse_config(EvalConfig, argv)).policies
        assert (spec.name, spec.shield) == (label, shield)
        assert type(make_pilot_factory(spec)(0)) is RandomPilot  # the runner wraps the env
    (bare,) = plan_evaluation(parse_config(EvalConfig, normalize_argv(args))).policies
    assert (bare.name, bare.shield) == ("random", None)


def test_help_explains_the_flags():
    out = subprocess.run([*CLI, "--help"], capture_output=True, text=True, timeout=60).stdout
    for flag in (
        "--policy.name",
        "--policy.path",
        "--scene",
        "--starts",
        "--time_limit_s",
        "--workers",
        "--record_repo_id",
        "--output_dir",
        "--shield.margin",
        "--shield.turn_steps",
        "--shield.held_turn",
        "--shield.turn_room",
        "--resume",
        "--continue_past_goal",
        "--backend",
        "--ray.address",
        "window_frontier (memoryless), smooth",
    ):
        assert flag in out
