"""Real ``uav-eval`` runs on the tiny scene: output files and schemas, determinism across
worker counts, Ctrl-C, and recording the rollouts into a LeRobot dataset."""

import contextlib
import csv
import json
import pickle
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, plan_evaluation
from uav_lerobot.evaluation.journal import JOURNAL
from uav_lerobot.evaluation.pipeline import evaluate
from uav_lerobot.experts.shield import GUARD_MARGIN, ShieldConfig
from uav_lerobot.testing.cli import interrupt_when_running

CLI = [sys.executable, "-m", "uav_lerobot.evaluation.cli"]
POLICIES = "random,frontier,window_frontier"
SUMMARY_KEYS = {
    "n_episodes",
    "coverage_mean",
    "coverage_std",
    "coverage_ci95",
    "time_mean",
    "time_std",
    "time_ci95",
    "collision_rate",
    "collision_ci95",
    "success_rate",
    "success_ci95",
    "coverage_at",
    "auc",
    "auc_ci95",
}
EPISODE_KEYS = {
    "policy",
    "scene",
    "start_index",
    "start_pose",
    "seed",
    "coverage",
    "time_s",
    "collided",
    "success",
    "steps",
    "return",
    "rooms_entered",
    "termination",
    "coverage_at",
    "auc",
}


def test_cli_run_writes_every_output(tmp_path):
    out = tmp_path / "eval"
    args = [f"--policy={POLICIES}", "--scenes=tiny", "--starts=2", "--time-limit-s=30"]
    proc = subprocess.run(
        [*CLI, *args, f"--output-dir={out}"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    policies = POLICIES.split(",")
    assert "| algorithm | scene | coverage % | time s | collision % | success % |" in proc.stdout

    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is True
    assert results["scenes"] == ["tiny"] and results["starts"] == {"tiny": [0, 7]}
    assert results["coverage_times"] == [30.0]
    assert results["config"]["time_limit_s"] == 30.0
    assert [p["name"] for p in results["policies"]] == policies
    for policy in policies:
        summary = results["results"][policy]["tiny"]
        assert set(summary) >= SUMMARY_KEYS and summary["n_episodes"] == 2
        assert 0.0 <= summary["coverage_mean"] <= 100.0
        assert set(summary["coverage_at"]) == {"30"}
        assert results["overall"][policy]["n_episodes"] == 2
    episodes = results["episodes"]
    assert len(episodes) == 2 * len(policies)
    assert all(set(e) >= EPISODE_KEYS for e in episodes)
    assert [(e["policy"], e["start_index"]) for e in episodes] == [
        (p, s) for p in policies for s in (0, 7)
    ]
    for e in episodes:
        assert 0 < e["time_s"] <= 30.0 and e["steps"] == round(e["time_s"] * 4)
        assert e["termination"] in ("collision", "success", "timeout")
        assert e["success"] == (e["coverage"] >= 80.0)

    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["policy"], r["scene"]) for r in rows] == [
        (p, s) for p in policies for s in ("tiny", "all")
    ]
    assert {"coverage_mean", "coverage_std", "success_ci95_low", "coverage_at_30s", "auc"} <= set(
        rows[0]
    )
    with (out / "episodes.csv").open() as f:
        episode_rows = list(csv.DictReader(f))
    assert len(episode_rows) == len(episodes)
    assert all(0.0 <= float(r["stalled_s"]) <= float(r["time_s"]) for r in episode_rows)
    md = (out / "results.md").read_text()
    assert all(f"| {p} | tiny | " in md for p in policies)
    for png in ["coverage_by_scene.png", *(f"visitation/{p}__tiny.png" for p in policies)]:
        img = cv2.imread(str(out / png))
        assert img is not None and img.shape[0] > 100 and img.shape[1] > 100, png


def _run(tmp_path: Path, workers: int):
    cfg = EvalConfig(
        policy=PolicyArgs(name=POLICIES),
        scene="tiny",
        starts=3,
        time_limit_s=30.0,
        workers=workers,
        progress=False,
        output_dir=str(tmp_path / f"w{workers}"),
    )
    return evaluate(plan_evaluation(cfg))


def test_results_do_not_depend_on_the_worker_count(tmp_path):
    one, two = _run(tmp_path, 1), _run(tmp_path, 2)
    assert one.complete and two.complete
    assert [r.to_dict() for r in one.records] == [r.to_dict() for r in two.records]
    assert len({r.seed for r in one.records}) == 3  # one seed per start, shared by policies
    assert one.visitation.keys() == two.visitation.keys()
    for key, vmap in one.visitation.items():
        assert np.array_equal(vmap.visited, two.visitation[key].visited)
        assert np.array_equal(vmap.observed, two.visitation[key].observed)


def test_the_shield_keeps_the_random_policy_from_colliding(tmp_path):
    def run(shield: bool):
        cfg = EvalConfig(
            policy=PolicyArgs(name="random"),
            scene="tiny",
            starts=3,
            time_limit_s=20.0,
            workers=1,
            shield=ShieldConfig(margin=GUARD_MARGIN if shield else None),
            progress=False,
            output_dir=str(tmp_path / f"shield_{shield}"),
        )
        return evaluate(plan_evaluation(cfg)).records

    bare, shielded = run(False), run(True)
    assert all(r.collided for r in bare) and all(r.policy == "random" for r in bare)
    assert not any(r.collided for r in shielded)
    assert all(r.policy == "random+shield" and r.time_s == 20.0 for r in shielded)
    assert all(r.shield_interventions is None for r in bare)
    assert all(0 < r.shield_interventions <= r.steps for r in shielded)
    assert all(0.0 <= r.stalled_s <= r.time_s for r in bare + shielded)
    assert [r.seed for r in bare] == [r.seed for r in shielded]


def test_ctrl_c_stops_the_workers_and_keeps_finished_episodes(tmp_path):
    out = tmp_path / "eval"
    # 180 random episodes (seconds each) come first, then 180 frontier ones (a minute or more
    # of sim time each): the run is far from over at the first finished episode.
    args = ["--policy=random,frontier", "--scenes=test_A,test_B,test_C", "--workers=2"]
    returncode, err = interrupt_when_running([*CLI, *args, f"--output-dir={out}"], 360)
    assert returncode == 130, err
    match = re.search(r"interrupted after (\d+) of 360 episodes", err)
    assert match and "Traceback" not in err, err
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False
    assert len(results["episodes"]) == int(match.group(1)) >= 1
    assert "Interrupted" in (out / "results.md").read_text()
    # Every finished episode is in the journal, from which --resume=true would go on.
    with (out / JOURNAL).open("rb") as f:
        pickle.load(f)  # the header
        journaled = []
        with contextlib.suppress(EOFError):
            while True:
                journaled.append(pickle.load(f)[1].record.to_dict())

    def key(e: dict) -> tuple:
        return e["policy"], e["scene"], e["start_index"]

    assert sorted(json.loads(json.dumps(journaled)), key=key) == sorted(
        results["episodes"], key=key
    )


@pytest.mark.slow
def test_recording_saves_every_rollout_as_a_lerobot_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.features import DEPTH_KEY, POSE_KEY
    from uav_lerobot.data.provenance import episode_provenance
    from uav_lerobot.evaluation.cli import main

    root = tmp_path / "dataset"
    args = ["--policy=random", "--scenes=tiny", "--starts=3", "--time-limit-s=10"]
    rec = ["--record-repo-id=local/eval_rollouts", f"--record-root={root}", "--progress=false"]
    assert main([*args, *rec, f"--output-dir={tmp_path / 'eval'}"]) == 0
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    ds = LeRobotDataset("local/eval_rollouts", root=root)
    assert ds.num_episodes == 3
    assert ds.num_frames == sum(e["steps"] for e in results["episodes"])
    assert DEPTH_KEY in ds.features and POSE_KEY in ds.features
    prov = episode_provenance(root)
    assert [p["start_index"] for p in prov] == [0, 4, 7]
    assert all(p["expert"] == "random" and p["scene"] == "tiny" for p in prov)
    assert [p["seed"] for p in prov] == [e["seed"] for e in results["episodes"]]
    # A second run into the same dataset is refused unless asked to append.
    assert main([*args, *rec, f"--output-dir={tmp_path / 'eval2'}"]) == 2
    resume = [*rec, "--record-resume=true"]
    assert main([*args, *resume, f"--output-dir={tmp_path / 'eval3'}"]) == 0
    assert LeRobotDataset("local/eval_rollouts", root=root).num_episodes == 6


def test_a_floor_plan_file_is_named_and_seeded_by_its_name_field(tmp_path, monkeypatch):
    """The same file, from two folders and spelled two ways, gives the same episodes under
    its ``name:``; two files with one name are refused."""
    source = Path(__file__).parents[1] / "rl" / "open_room.yaml"
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "room.yaml").write_text(source.read_text())
    monkeypatch.chdir(tmp_path)

    def run(scene: str):
        cfg = EvalConfig(
            policy=PolicyArgs(name="random"),
            scene=scene,
            starts=2,
            time_limit_s=5.0,
            workers=1,
            progress=False,
            output_dir=str(tmp_path / "out" / str(len(scene))),
        )
        plan = plan_evaluation(cfg)
        assert plan.scenes == ("open_room",) and plan.scene_files == {"open_room": scene}
        return evaluate(plan).records

    here, there = run("a/room.yaml"), run(f"{tmp_path}/b/../b/room.yaml")
    assert [r.scene for r in here] == ["open_room", "open_room"]
    assert [(r.seed, r.coverage, r.steps) for r in here] == [
        (r.seed, r.coverage, r.steps) for r in there
    ]
    with pytest.raises(ValueError, match="names 'open_room' twice"):
        plan_evaluation(EvalConfig(scene="a/room.yaml,b/room.yaml", output_dir=str(tmp_path)))


def test_continue_past_goal_flies_on_and_reports_the_time_to_80_percent(tmp_path):
    from uav_lerobot.evaluation.cli import main
    from uav_lerobot.evaluation.report import read_episodes_csv

    args = ["--policy=frontier,random", "--scenes=tiny", "--starts=2", "--time-limit-s=40"]
    args += ["--workers=1", "--progress=false"]
    stop, past = tmp_path / "stop", tmp_path / "past"
    assert main([*args, f"--output-dir={stop}"]) == 0
    assert main([*args, "--continue-past-goal=true", f"--output-dir={past}"]) == 0

    def rows(out: Path, name: str) -> list[dict[str, str]]:
        with (out / name).open() as f:
            return list(csv.DictReader(f))

    # Without the flag the files keep their columns.
    assert "time_to_goal_s" not in rows(stop, "episodes.csv")[0]
    assert "time_to_goal_mean" not in rows(stop, "results.csv")[0]
    ended, went_on = rows(stop, "episodes.csv"), rows(past, "episodes.csv")
    assert [a["termination"] for a in ended] == ["success"] * 2 + ["collision"] * 2
    for a, b in zip(ended, went_on, strict=True):
        assert (a["policy"], a["seed"], a["success"]) == (b["policy"], b["seed"], b["success"])
        if a["termination"] == "success":  # the frontier expert: the same flight up to 80 %
            assert b["time_to_goal_s"] == a["time_s"] and b["termination"] == "timeout"
            assert float(b["time_s"]) == 40.0 and float(b["coverage"]) > float(a["coverage"])
            assert float(b["return"]) > float(a["return"])  # the bonus once, then new cells
        else:  # random actions collide before 80 %: nothing changes
            assert b["time_to_goal_s"] == "" and a["termination"] == "collision"
            assert {**a, "time_to_goal_s": ""} == b
    assert [r.time_to_goal_s for r in read_episodes_csv(past / "episodes.csv")] == [
        float(r["time_to_goal_s"]) if r["time_to_goal_s"] else None for r in went_on
    ]
    results = json.loads((past / "results.json").read_text())
    assert results["config"]["continue_past_goal"] is True
    frontier, random = results["overall"]["frontier"], results["overall"]["random"]
    times = [float(r["time_to_goal_s"]) for r in went_on if r["policy"] == "frontier"]
    assert frontier["time_to_goal_mean"] == pytest.approx(np.mean(times))
    assert random["time_to_goal_mean"] is None and random["time_to_goal_ci95"] == [None, None]
    assert [e["time_to_goal_s"] for e in results["episodes"]][2:] == [None, None]
    md = (past / "results.md").read_text()
    assert "| success % | time to 80 % s |" in md and "| random | tiny | " in md
    assert "time to 80 %" not in (stop / "results.md").read_text()
