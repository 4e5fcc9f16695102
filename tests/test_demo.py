"""``uav-demo``: the pure helpers (fast) and the whole pipeline end to end (slow)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uav_lerobot.pipeline.helpers import (
    DEMO_MARKER,
    OFFLINE_ENDPOINT,
    OutputDirError,
    child_env,
    display_command,
    eval_headlines,
    last_log_line,
    parse_train_losses,
    prepare_output_dir,
    tree_differences,
    tree_digest,
)

BIN = Path(sys.executable).parent


# -- child environments ---------------------------------------------------------------------------
def test_child_env_offline_isolated_and_tokenless(tmp_path: Path) -> None:
    base = {"PATH": "/bin", "HF_TOKEN": "secret", "HUGGING_FACE_HUB_TOKEN": "s2", "HF_HOME": "/u"}
    env = child_env(base, tmp_path)
    assert env["PATH"] == "/bin"
    assert "HF_TOKEN" not in env and "HUGGING_FACE_HUB_TOKEN" not in env
    assert env["HF_HOME"] == str(tmp_path / "hf_home")
    assert env["HF_LEROBOT_HOME"] == str(tmp_path / "lerobot_home")
    assert env["HF_HUB_OFFLINE"] == "1"
    assert env["HF_ENDPOINT"] == OFFLINE_ENDPOINT
    for key in ("HF_HUB_DISABLE_XET", "HF_HUB_DISABLE_TELEMETRY", "HF_HUB_DISABLE_UPDATE_CHECK"):
        assert env[key] == "1"
    assert env["WANDB_MODE"] == "disabled"
    assert base["HF_TOKEN"] == "secret"  # the caller's mapping is not modified


def test_child_env_hub_is_loopback_only(tmp_path: Path) -> None:
    env = child_env({}, tmp_path, hub_url="http://127.0.0.1:8765/")
    assert env["HF_ENDPOINT"] == "http://127.0.0.1:8765"
    assert env["HF_HUB_OFFLINE"] == "0"
    assert env["HF_TOKEN"]
    for url in ("https://huggingface.co", "http://10.0.0.1:80", "http://127.0.0.1.evil.com:1"):
        with pytest.raises(ValueError, match="non-loopback"):
            child_env({}, tmp_path, hub_url=url)


# -- command display and logs ---------------------------------------------------------------------
def test_display_command_relative_paths_quotes_and_env(tmp_path: Path) -> None:
    cmd = [
        str(tmp_path / ".venv/bin/uav-record"),
        f"--root={tmp_path}/out/ds",
        '--operation.feature_names=["a", "b"]',
        "/elsewhere/x",
    ]
    shown = display_command(cmd, tmp_path, {"HF_ENDPOINT": "http://127.0.0.1:1"})
    assert shown == (
        "HF_ENDPOINT=http://127.0.0.1:1 .venv/bin/uav-record --root=out/ds "
        '\'--operation.feature_names=["a", "b"]\' /elsewhere/x'
    )


def test_last_log_line_follows_tqdm_updates(tmp_path: Path) -> None:
    log = tmp_path / "x.log"
    assert last_log_line(log) == ""  # missing
    log.write_bytes(b"start\nTraining: 1/9\rTraining: 2/9\r\x1b[31mTraining: 3/9\x1b[0m\r\n\n")
    assert last_log_line(log) == "Training: 3/9"
    log.write_text("x" * 300)
    assert last_log_line(log, width=20) == "x" * 17 + "..."


def test_parse_train_losses() -> None:
    log = (
        "INFO step:30 smpl:2K ep:3 epch:0.6 loss:0.456 grdn:1.2 lr:1.0e-04\n"
        "INFO step:300 smpl:19K ep:30 epch:6 loss:0.390 grdn:0.9\n"
        "INFO step:2.5K smpl:64K loss:0.2\n"
        "INFO Checkpoint policy after step 300\n"
    )
    assert parse_train_losses(log) == [(30, 0.456), (300, 0.390), (2500, 0.2)]


# -- pushed vs pulled trees -----------------------------------------------------------------------
def _tree(root: Path, files: dict[str, bytes]) -> Path:
    for rel, data in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(data)
    return root


def test_tree_digest_ignores_prefixes(tmp_path: Path) -> None:
    root = _tree(
        tmp_path / "a",
        {"meta/info.json": b"{}", "images/x.png": b"p", ".cache/h/y": b"c", "imagesX": b"i"},
    )
    digest = tree_digest(root, ignore=("images/", ".cache/"))
    assert sorted(digest) == ["imagesX", "meta/info.json"]
    assert digest["meta/info.json"] == (
        "44136fa355b3678a1146ad16f7e8649e94fb4fc21fe77e8310c060f61caaff8a"
    )


def test_tree_differences() -> None:
    pushed = {"a": "1", "b": "2"}
    assert (
        tree_differences(pushed, {"a": "1", "b": "2", "README.md": "r", ".gitattributes": "g"})
        == []
    )
    problems = tree_differences(pushed, {"a": "9", "c": "3"})
    assert problems == [
        "missing in the pulled copy: b",
        "content differs: a",
        "not pushed but pulled: c",
    ]


def test_eval_headlines() -> None:
    summary = {
        "n_episodes": 3,
        "coverage_mean": 80.5,
        "coverage_std": 0.4,
        "time_mean": 153.5,
        "collision_rate": 0.0,
        "success_rate": 100.0,
    }
    results = {
        "policies": [{"name": "frontier"}],
        "results": {"frontier": {"test_A": summary}},
        "overall": {"frontier": {**summary, "coverage_mean": 1.0}},
    }
    expected = {k: v for k, v in summary.items() if k != "n_episodes"}
    assert eval_headlines(results, "test_A") == [{"policy": "frontier", "episodes": 3, **expected}]
    assert eval_headlines(results)[0]["coverage_mean"] == 1.0


# -- output directory guard -----------------------------------------------------------------------
def test_prepare_output_dir(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    prepare_output_dir(out)  # missing: created and marked
    assert (out / DEMO_MARKER).is_file()
    (out / "old_stage").mkdir()
    prepare_output_dir(out)  # ours: wiped
    assert sorted(p.name for p in out.iterdir()) == [DEMO_MARKER]

    legacy = _tree(tmp_path / "legacy", {"flight.png": b"png"})  # the old scripted demo's output
    prepare_output_dir(legacy)
    assert sorted(p.name for p in legacy.iterdir()) == [DEMO_MARKER]

    foreign = _tree(tmp_path / "foreign", {"thesis.tex": b"keep me"})
    with pytest.raises(OutputDirError, match="not written by uav-demo"):
        prepare_output_dir(foreign)
    assert (foreign / "thesis.tex").read_bytes() == b"keep me"
    with pytest.raises(OutputDirError, match="not a directory"):
        prepare_output_dir(foreign / "thesis.tex")


# -- the CLI --------------------------------------------------------------------------------------
def test_help_lists_the_options() -> None:
    out = subprocess.run(
        [str(BIN / "uav-demo"), "--help"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    for flag in (
        "--output_dir",
        "--seed",
        "--episodes",
        "--bc_steps",
        "--finetune_steps",
        "--eval_starts",
        "--eval_scene",
    ):
        assert flag in out.stdout


def test_failing_stage_stops_with_its_name(tmp_path: Path) -> None:
    out_dir = tmp_path / "demo"
    proc = subprocess.run(
        [str(BIN / "uav-demo"), f"--output-dir={out_dir}", "--scene=no_such_scene"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 1
    assert (
        "$ " in proc.stdout and "uav-record --expert=frontier --scene=no_such_scene" in proc.stdout
    )
    assert "stage 1/7 (record expert data (uav-record)) failed" in proc.stderr
    assert "uav-record exited with status" in proc.stderr
    assert "[2/7]" not in proc.stdout  # nothing after the failed stage ran
    assert (out_dir / "logs" / "1_uav-record.log").is_file()


def test_refuses_a_foreign_output_dir(tmp_path: Path) -> None:
    (tmp_path / "mine.txt").write_text("x")
    proc = subprocess.run(
        [str(BIN / "uav-demo"), f"--output_dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    assert "not written by uav-demo" in proc.stderr
    assert (tmp_path / "mine.txt").read_text() == "x"


# -- end to end -----------------------------------------------------------------------------------
SMALL = [
    "--scene=tiny",
    "--episodes=2",
    "--action_noise=0",
    "--bc_steps=20",
    "--bc_batch_size=16",
    "--finetune_steps=400",
    "--finetune_prefill=200",
    "--updates_per_step=0.02",
    "--finetune_batch_size=32",
    "--finetune_time_limit_s=60",
    "--eval_scene=tiny",
    "--eval_starts=2",
    "--eval_time_limit_s=30",
    "--viz_seconds=10",
    "--workers=1",
    "--seed=3",
]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One real ``uav-demo`` run with small settings: (output dir, stdout)."""
    work = tmp_path_factory.mktemp("demo")
    out_dir = work / "out"
    proc = subprocess.run(
        [str(BIN / "uav-demo"), f"--output_dir={out_dir}", *SMALL],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=work,
    )
    assert proc.returncode == 0, f"uav-demo failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return out_dir, proc.stdout


@pytest.mark.slow
def test_demo_prints_commands_progress_and_summary(demo_run: tuple[Path, str]) -> None:
    out_dir, stdout = demo_run
    for cli in (
        "uav-record",
        "uav-augment",
        "lerobot-edit-dataset",
        "lerobot-train --policy.type=uav_bc",
        "uav-finetune --policy.path=",
        "uav-hub serve",
        "uav-hub push",
        "uav-hub pull",
        "uav_lerobot.pipeline.policy_hub push",
        "uav_lerobot.pipeline.policy_hub pull",
        "uav-eval --policy=frontier --policy.path=",
        "uav-viz --policy.path=",
    ):
        assert f"bin/{cli}" in stdout or f"-m {cli}" in stdout, cli
    for n in range(1, 8):
        assert f"[{n}/7] " in stdout and "done in" in stdout.split(f"[{n}/7] ")[-1]
    assert "uav-demo finished in" in stdout
    assert "| frontier |" in stdout and "| bc_sac |" in stdout
    assert "pulled copies equal the pushed ones" in stdout
    summary = json.loads((out_dir / "summary.json").read_text())
    assert len(summary["stage_wall_time_s"]) == 7
    assert (out_dir / "summary.md").read_text().startswith("# uav-demo summary")
    assert (out_dir / DEMO_MARKER).is_file()


@pytest.mark.slow
def test_demo_datasets(demo_run: tuple[Path, str]) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from uav_lerobot.data.provenance import episode_provenance

    out_dir, _ = demo_run
    recorded = LeRobotDataset("local/uav_expert", root=out_dir / "datasets/uav_expert")
    assert recorded.meta.total_episodes == 2
    prov = episode_provenance(out_dir / "datasets/uav_expert")
    assert [p["scene"] for p in prov] == ["tiny", "tiny"]
    assert [p["expert"] for p in prov] == ["frontier", "frontier"]
    augmented = LeRobotDataset("local/uav_expert_aug", root=out_dir / "datasets/uav_expert_aug")
    assert augmented.meta.total_episodes == 4  # originals + mirror images
    assert augmented.meta.total_frames == 2 * recorded.meta.total_frames
    pulled = LeRobotDataset("demo/uav_expert_aug", root=out_dir / "hub/pulled/uav_expert_aug")
    assert pulled.meta.total_episodes == 4 and len(pulled) == len(augmented)
    first, again = augmented[0], pulled[0]
    for key in ("action", "observation.depth_line", "observation.occupancy"):
        assert (first[key] == again[key]).all(), key


@pytest.mark.slow
def test_demo_pulled_copies_equal_pushed(demo_run: tuple[Path, str]) -> None:
    out_dir, _ = demo_run
    pushed = tree_digest(out_dir / "datasets/uav_expert_aug", ignore=("images/", ".cache/"))
    pulled = tree_digest(out_dir / "hub/pulled/uav_expert_aug")
    assert tree_differences(pushed, pulled) == []
    assert any(p.startswith("data/") and p.endswith(".parquet") for p in pushed)
    model = out_dir / "finetune/bc_sac/checkpoints/last/pretrained_model"
    pulled_model = out_dir / "hub/pulled/uav_bc_sac"
    assert tree_differences(tree_digest(model), tree_digest(pulled_model)) == []
    assert (model / "model.safetensors").read_bytes() == (
        pulled_model / "model.safetensors"
    ).read_bytes()
    # the loopback Hub's own store holds both repos
    assert (out_dir / "hub/server/repos/datasets/demo/uav_expert_aug").is_dir()
    assert (out_dir / "hub/server/repos/models/demo/uav_bc_sac").is_dir()


@pytest.mark.slow
def test_demo_checkpoints_load(demo_run: tuple[Path, str]) -> None:
    import numpy as np

    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.evaluation import load_checkpoint_pilot

    out_dir, _ = demo_run
    bc = out_dir / "train/uav_bc/checkpoints/last/pretrained_model"
    assert json.loads((bc / "config.json").read_text())["type"] == "uav_bc"
    pulled = out_dir / "hub/pulled/uav_bc_sac"
    assert json.loads((pulled / "config.json").read_text())["type"] == "uav_sac"
    pilot = load_checkpoint_pilot(pulled)
    env = ExploreEnv(scene="tiny", observations="O4")
    obs, _ = env.reset(seed=0)
    action = np.asarray(pilot.act(env, obs))
    env.close()
    assert action.shape == (2,) and 0 <= action[0] <= 1 and -1 <= action[1] <= 1


@pytest.mark.slow
def test_demo_evaluation_and_plots(demo_run: tuple[Path, str]) -> None:
    out_dir, _ = demo_run
    results = json.loads((out_dir / "eval/results.json").read_text())
    assert results["scenes"] == ["tiny"]
    names = [p["name"] for p in results["policies"]]
    assert names == ["frontier", "bc_sac"]
    for name in names:
        assert results["results"][name]["tiny"]["n_episodes"] == 2
    assert results["complete"] is True
    for rel in (
        "eval/results.md",
        "eval/results.csv",
        "eval/coverage_by_scene.png",
        "finetune/bc_sac/curves.png",
        "finetune/bc_sac/curves.csv",
    ):
        assert (out_dir / rel).stat().st_size > 100, rel
    assert len(list((out_dir / "eval/visitation").glob("*.png"))) == 2


@pytest.mark.slow
def test_demo_rrd(demo_run: tuple[Path, str]) -> None:
    from rerun.experimental import RrdReader

    out_dir, _ = demo_run
    rrd = out_dir / "rollout.rrd"
    assert rrd.stat().st_size > 10_000
    entities = {c.entity_path for c in RrdReader(rrd).store().stream().to_chunks()}
    for entity in ("/map/plan", "/map/trajectory", "/camera/depth", "/plots/coverage"):
        assert entity in entities, entity


@pytest.mark.slow
def test_demo_keeps_caches_inside_its_output_dir(demo_run: tuple[Path, str]) -> None:
    out_dir, _ = demo_run
    assert (out_dir / "hf_home").is_dir()
    home = Path(os.environ["HF_LEROBOT_HOME"])  # the test session's (conftest)
    assert not (home / "local" / "uav_expert").exists()
    assert not (home / "demo").exists()
