"""``uav-record``: options, recipes, resume, real kill -9 / Ctrl-C, and LeRobot's own tools."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.cli_args import underscore_flags
from uav_lerobot.data.features import decode_frame
from uav_lerobot.data.provenance import (
    PROVENANCE_FILE,
    episode_provenance,
    parse_task,
    read_sidecar,
)
from uav_lerobot.data.record_cli import (
    RecordConfig,
    entries_from_config,
    load_recipe,
    main,
    make_pilot,
)
from uav_lerobot.data.recorder import RecorderError, default_root

UAV_RECORD = str(Path(sys.executable).parent / "uav-record")
VIZ = str(Path(sys.executable).parent / "lerobot-dataset-viz")
REPO_ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--expert=reactive", "--scene=tiny", "--progress=false"]


def seeded_on_tiny(expert: str, root: Path, *extra: str) -> list[str]:
    """uav-record flags for seed-0 episodes of ``expert`` on tiny into ``root``."""
    return [
        f"--expert={expert}",
        "--scene=tiny",
        "--repo-id=local/cli",
        f"--root={root}",
        "--seed=0",
        *extra,
        "--progress=false",
    ]


def load(root: Path, repo_id: str = "local/cli"):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root)


def seeds(root: Path) -> list[int]:
    return [p["seed"] for p in episode_provenance(root)]


def test_help_explains_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for option in (
        "expert",
        "mode",
        "scene",
        "episodes",
        "repo_id",
        "root",
        "resume",
        "seed",
        "controller",
        "spawn",
        "time_limit_s",
        "task",
        "recipe",
        "progress",
        "shield.margin",
        "shield.turn_steps",
        "backend",
        "ray.address",
        "ray.connect_timeout_s",
        "workers",
    ):
        assert f"--{option} " in out, option
    for word in (
        "frontier_challenging",
        "gamepad",
        "keyboard",
        "reactive",
        "HF_LEROBOT_HOME",
        "kill -9",
        "DISCARD",
        "--repo-id",
    ):
        assert word in out, word


def test_dashed_options_are_accepted() -> None:
    assert underscore_flags(["--repo-id=a/b", "--time-limit-s=3", "x-y", "--seed=-1"]) == [
        "--repo_id=a/b",
        "--time_limit_s=3",
        "x-y",
        "--seed=-1",
    ]


def test_thesis_recipe() -> None:
    recipe = load_recipe(REPO_ROOT / "datasets/thesis_expert.yaml")
    assert recipe.total_episodes == 30 and recipe.description
    assert {e.scene for e in recipe.entries} == {"train_1", "train_2", "train_3"}
    assert sum(e.episodes for e in recipe.entries if e.mode == "challenging") == 5
    assert all(e.expert == "frontier" and e.seed is not None for e in recipe.entries)
    seeds_used = [e.seed + i for e in recipe.entries for i in range(e.episodes)]
    assert len(set(seeds_used)) == 30


def test_smooth_recipe_records_training_floors_only() -> None:
    recipe = load_recipe(REPO_ROOT / "datasets/smooth_expert.yaml")
    assert recipe.total_episodes == 50 and recipe.description
    assert all(e.expert == "smooth" and e.seed is not None for e in recipe.entries)
    generated = [e.scene for e in recipe.entries if e.scene.startswith("gen:")]
    assert len(generated) == 10 and all(int(s[4:]) >= 1000 for s in generated)
    assert {e.scene for e in recipe.entries} - set(generated) == {"train_1", "train_2", "train_3"}
    seeds_used = [e.seed + i for e in recipe.entries for i in range(e.episodes)]
    assert len(set(seeds_used)) == 50


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("entries: 3", "list of 'entries'"),
        ("entries: [{scene: tiny, expert: reactive}]", "needs scene, expert and episodes"),
        ("entries: [{scene: tiny, expert: reactive, episodes: 1, colour: red}]", "unknown keys"),
        ("entries: [{scene: tiny, expert: pilotless, episodes: 1}]", "unknown expert"),
        ("entries: [{scene: tiny, expert: reactive, mode: challenging, episodes: 1}]", "frontier"),
        ("entries: [{scene: tiny, expert: reactive, episodes: 1, spawn: north}]", "spawn"),
    ],
)
def test_bad_recipes_are_refused(tmp_path: Path, body: str, message: str) -> None:
    path = tmp_path / "r.yaml"
    path.write_text(body)
    with pytest.raises(RecorderError, match=message):
        load_recipe(path)


def test_make_pilot() -> None:
    assert make_pilot("reactive").kind == "reactive"
    with pytest.raises(RecorderError, match="unknown expert"):
        make_pilot("autopilot")
    assert make_pilot("frontier").kind == "frontier"
    assert make_pilot("frontier", mode="challenging").kind == "frontier_challenging"
    assert make_pilot("smooth", seed=1).kind == "smooth"


def test_records_resumes_and_refuses(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "ds"
    base = [*SHORT, "--repo-id=local/cli", f"--root={root}", "--seed=5", "--time-limit-s=3"]
    assert main([*base, "--episodes=2"]) == 0
    assert seeds(root) == [5, 6] and len(load(root)) == 24
    assert main([*base, "--episodes=2"]) == 2  # exists, no --resume
    assert "--resume=true" in capsys.readouterr().err
    assert main([*base, "--episodes=2", "--resume=true"]) == 0  # complete already: no-op
    assert seeds(root) == [5, 6]
    assert main([*base, "--episodes=3", "--resume=true"]) == 0
    assert seeds(root) == [5, 6, 7]
    assert main([*base, "--scene=nowhere"]) == 2 and "unknown scene" in capsys.readouterr().err
    assert seeds(root) == [5, 6, 7]
    assert main([*SHORT, "--repo-id=local/default_root", "--time-limit-s=1"]) == 0
    assert load(default_root("local/default_root"), "local/default_root").num_episodes == 1


def test_the_task_is_recorded_as_written(tmp_path: Path) -> None:
    """A colon would make YAML (draccus) read the flag as a mapping; the task keeps it."""
    root = tmp_path / "ds"
    task = "Explore the floor: find every room"
    args = [*SHORT, "--repo-id=local/cli", f"--root={root}", "--time-limit-s=1", f"--task={task}"]
    assert main(args) == 0
    (stored,) = load(root).meta.episodes[0]["tasks"]
    assert parse_task(stored)[0] == task


def test_recipe_records_every_entry(tmp_path: Path) -> None:
    recipe = tmp_path / "mini.yaml"
    recipe.write_text(
        "description: two tiny entries\nentries:\n"
        "  - {scene: tiny, expert: reactive, episodes: 2, seed: 10, time_limit_s: 2}\n"
        "  - {scene: tiny, expert: reactive, episodes: 1, seed: 20, time_limit_s: 2, spawn: 0}\n"
    )
    root = tmp_path / "ds"
    args = ["--repo-id=local/cli", f"--root={root}", f"--recipe={recipe}", "--progress=false"]
    assert main(args) == 0
    prov = episode_provenance(root)
    assert [(p["seed"], p["spawn_spec"]) for p in prov] == [(10, "train"), (11, "train"), (20, 0)]
    assert main([*args, "--resume=true"]) == 0 and load(root).num_episodes == 3


RUN = ["--repo-id=local/cli", "--seed=0", "--episodes=3", "--time-limit-s=10", "--resume=true"]


def _start(root: Path) -> subprocess.Popen:
    args = [UAV_RECORD, *SHORT, *RUN, f"--root={root}"]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_mid_episode(proc: subprocess.Popen, root: Path, min_saved: int) -> int:
    """Block until ``min_saved`` episodes are committed and the next one has staged frames."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        saved = len(read_sidecar(root)) if (root / PROVENANCE_FILE).is_file() else 0
        staged = root / "images/observation.images.semantic" / f"episode-{saved:06d}"
        if saved >= min_saved and staged.is_dir() and len(list(staged.glob("*.png"))) >= 3:
            return saved
        time.sleep(0.01)
    raise AssertionError("the recorder never got going")


def _check_loadable(root: Path, episodes: int) -> None:
    ds = load(root)
    assert ds.num_episodes == episodes and len(ds) == 40 * episodes
    assert seeds(root) == list(range(episodes))
    for i in range(0, len(ds), 7):
        frame = decode_frame(ds[i])
        assert frame["occupancy"].shape == (64, 64) and frame["done"][0] == (i % 40 == 39)


@pytest.mark.slow
def test_kill9_and_ctrl_c_keep_finished_episodes(tmp_path: Path) -> None:
    """Real signals to a real ``uav-record`` in the middle of an episode, then a resume."""
    root = tmp_path / "ds"
    proc = _start(root)
    saved = _wait_mid_episode(proc, root, min_saved=1)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert (root / "images").is_dir()  # killed mid-episode: its staging frames are left
    _check_loadable(root, saved)

    proc = _start(root)  # --resume=true: cleans up, then continues with the missing seeds
    saved = _wait_mid_episode(proc, root, min_saved=saved + 1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err, err[-2000:]
    assert not (root / "images").exists()
    _check_loadable(root, saved)

    assert main([*SHORT, *RUN, f"--root={root}"]) == 0  # the same command completes the run
    _check_loadable(root, 3)


@pytest.fixture(scope="module")
def two_datasets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("tools")
    roots = (base / "a", base / "b")
    for root, seed in zip(roots, ("1", "2"), strict=True):
        args = [*SHORT, f"--repo-id=local/{root.name}", f"--root={root}", f"--seed={seed}"]
        assert main([*args, "--episodes=2", "--time-limit-s=2"]) == 0
    return roots


def test_merge_datasets(two_datasets: tuple[Path, Path], tmp_path: Path) -> None:
    from lerobot.datasets import merge_datasets

    a, b = (load(r, f"local/{r.name}") for r in two_datasets)
    merged = merge_datasets([a, b], output_repo_id="local/merged", output_dir=tmp_path / "m")
    assert merged.num_episodes == 4 and len(merged) == len(a) + len(b)
    again = load(tmp_path / "m", "local/merged")
    for i, src in ((0, a[0]), (len(a), b[0])):
        got, want = decode_frame(again[i]), decode_frame(src)
        assert all(np.array_equal(got[k], want[k]) for k in want)
    assert not (tmp_path / "m" / PROVENANCE_FILE).exists()  # LeRobot drops the sidecar...
    assert seeds(tmp_path / "m") == [1, 2, 2, 3]  # ...the task strings keep the provenance


@pytest.mark.slow
def test_lerobot_dataset_viz_writes_an_rrd(two_datasets: tuple[Path, Path], tmp_path: Path) -> None:
    root = two_datasets[0]
    proc = subprocess.run(
        [
            VIZ,
            "--repo-id",
            "local/a",
            "--root",
            str(root),
            "--episode-index",
            "0",
            "--save",
            "1",
            "--output-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rrd = list(tmp_path.glob("*.rrd"))
    assert len(rrd) == 1 and rrd[0].stat().st_size > 10_000


def test_frontier_episode(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    args = seeded_on_tiny("frontier_challenging", root, "--time-limit-s=10")
    assert main(args) == 0
    (prov,) = episode_provenance(root)
    assert (prov["expert"], prov["mode"], prov["pilot"]) == (
        "frontier",
        "challenging",
        "frontier_challenging",
    )
    ds = load(root)
    assert ds.num_episodes == 1 and len(ds) == prov["steps"] and prov["final_coverage"] > 0


def test_window_frontier_episode(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    args = seeded_on_tiny("window_frontier", root)
    assert main(args) == 0
    (prov,) = episode_provenance(root)
    assert (prov["expert"], prov["pilot"]) == ("window_frontier", "window_frontier")
    assert prov["success"] and prov["end"] == "terminated" and not prov["collided"], prov
    assert load(root).num_episodes == 1


def test_smooth_episode(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    assert main(seeded_on_tiny("smooth", root)) == 0
    (prov,) = episode_provenance(root)
    assert (prov["expert"], prov["pilot"]) == ("smooth", "smooth")
    assert prov["success"] and not prov["collided"], prov
    assert load(root).num_episodes == 1


def test_dagger_options_are_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = [*SHORT, "--repo-id=local/cli", f"--root={tmp_path / 'ds'}", "--time-limit-s=1"]
    assert main([*base, "--beta=0.5"]) == 2
    assert "--beta applies to DAgger only: give --learner-path too" in capsys.readouterr().err
    assert main([*base, f"--learner-path={tmp_path / 'missing'}"]) == 2
    assert f"learner {tmp_path / 'missing'}" in capsys.readouterr().err
    assert main([*base, "--learner-path=x", "--expert=keyboard"]) == 2
    assert "needs a scripted expert" in capsys.readouterr().err
    assert main([*base, "--learner-path=x", "--beta=2"]) == 2
    assert "beta must be in [0, 1]" in capsys.readouterr().err
    assert not (tmp_path / "ds").exists()


@pytest.mark.slow
def test_dagger_records_with_a_trained_checkpoint(
    trained_uav_bc_checkpoint: Path, tmp_path: Path
) -> None:
    root = tmp_path / "ds"
    args = seeded_on_tiny(
        "frontier",
        root,
        "--episodes=2",
        "--time-limit-s=5",
        f"--learner-path={trained_uav_bc_checkpoint}",
        "--beta=0.25",
    )
    assert main(args) == 0
    provs = episode_provenance(root)
    assert [p["seed"] for p in provs] == [0, 1]
    for p in provs:
        assert (p["pilot"], p["expert"], p["beta"]) == ("dagger_frontier", "frontier", 0.25)
        assert p["learner"] == str(trained_uav_bc_checkpoint)
        assert 0 < p["learner_steps"] <= p["steps"]
    assert main([*args, "--resume=true", "--episodes=3"]) == 0  # same learner: seed 2 only
    assert seeds(root) == [0, 1, 2]
    assert load(root).num_episodes == 3


@pytest.mark.slow
def test_dagger_with_a_shielded_learner(trained_uav_bc_checkpoint: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    args = seeded_on_tiny(
        "window_frontier",
        root,
        "--episodes=2",
        "--time-limit-s=30",
        f"--learner-path={trained_uav_bc_checkpoint}",
        "--shield.margin=0.01",
    )
    assert main(args) == 0
    provs = episode_provenance(root)
    assert [p["seed"] for p in provs] == [0, 1]
    for p in provs:
        assert p["shield"]["margin"] == 0.01 and p["pilot"] == "dagger_window_frontier"
        assert p["learner_steps"] == p["steps"] and not p["collided"], p
    # The shielded flights are other flights: their seeds do not count for the bare ones.
    bare = [a for a in args if a != "--shield.margin=0.01"]
    assert main([*bare, "--resume=true", "--episodes=1", "--time-limit-s=1"]) == 0
    assert seeds(root) == [0, 1, 0]


def test_a_scene_list_records_the_episodes_on_each_scene() -> None:
    entries = entries_from_config(RecordConfig(scene="tiny, train_1", episodes=2, seed=5))
    assert [(e.scene, e.episodes, e.seed) for e in entries] == [("tiny", 2, 5), ("train_1", 2, 5)]
    with pytest.raises(RecorderError, match="--scene is empty"):
        entries_from_config(RecordConfig(scene=" , "))
