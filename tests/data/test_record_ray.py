"""``uav-record --backend=ray`` on a Ray of this machine (loopback only, 2 CPUs): the frames equal
a local recording's, a crashed task is run again, kill -9 of the driver keeps every committed
episode and ``--resume`` completes the run, and bad input is one line."""

import contextlib
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.data import ray_record
from uav_lerobot.data.provenance import PROVENANCE_FILE, episode_provenance, read_sidecar
from uav_lerobot.data.record_cli import RecipeEntry, main, record_entries
from uav_lerobot.data.recorder import DatasetRecorder, repair_dataset
from uav_lerobot.ray_cluster import RayBackendError

requires_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="ray is not installed (pip install 'uav-lerobot[ray]')",
)
UAV_RECORD = str(Path(sys.executable).parent / "uav-record")
#: Three short seeded episodes of the reactive wanderer on the tiny floor.
ENTRY = RecipeEntry(scene="tiny", expert="reactive", episodes=3, seed=0, time_limit_s=5)


def _frames(root: Path) -> dict[str, np.ndarray]:
    """Every column of the dataset at ``root`` but the image files' paths, as arrays."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/ray", root=root)
    rows = [ds[i] for i in range(len(ds))]
    return {
        key: np.stack([np.asarray(r[key]) for r in rows]) for key in rows[0] if key != "task_index"
    }


def _record(root: Path, entries: list[RecipeEntry], on_ray: bool, resume: bool = False) -> None:
    with DatasetRecorder("local/ray", root, resume=resume) as recorder:
        if on_ray:
            ray_record.record_entries_on_ray(entries, recorder, progress=False)
        else:
            record_entries(entries, recorder, progress=False)


@requires_ray
@pytest.mark.slow
def test_ray_records_the_frames_of_a_local_recording(ray_here: None, tmp_path: Path) -> None:
    frontier = RecipeEntry(scene="tiny", expert="frontier", episodes=2, seed=7, time_limit_s=4)
    entries = [ENTRY, frontier]
    _record(tmp_path / "local", entries, on_ray=False)
    _record(tmp_path / "ray", entries, on_ray=True)
    local, on_ray = _frames(tmp_path / "local"), _frames(tmp_path / "ray")
    assert local.keys() == on_ray.keys() and {"action", "observation.pose"} <= local.keys()
    for key, column in local.items():
        np.testing.assert_array_equal(on_ray[key], column, err_msg=key)
    tasks = [episode_provenance(tmp_path / run) for run in ("local", "ray")]
    assert [(p["seed"], p["spawn"], p["steps"]) for p in tasks[1]] == [
        (p["seed"], p["spawn"], p["steps"]) for p in tasks[0]
    ]
    assert [p["seed"] for p in tasks[1]] == [0, 1, 2, 7, 8]


@requires_ray
@pytest.mark.slow
def test_a_crashed_task_runs_again_and_a_cut_off_run_resumes(
    ray_here: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    marker = tmp_path / "crashed"
    fly_task = ray_record.fly_task

    def crash_once(settings: ray_record.TaskSettings, job: ray_record.EpisodeTask):
        if job.seed == 1 and not marker.exists():
            marker.touch()
            os._exit(1)  # the worker process dies, as on a lost node
        return fly_task(settings, job)

    monkeypatch.setattr(ray_record, "fly_task", crash_once)
    root = tmp_path / "ds"
    _record(root, [replace(ENTRY, episodes=2)], on_ray=True)
    assert marker.exists()
    assert [p["seed"] for p in episode_provenance(root)] == [0, 1]
    # The same entry with more episodes on --resume: only the missing seeds fly.
    _record(root, [ENTRY], on_ray=True, resume=True)
    assert [p["seed"] for p in episode_provenance(root)] == [0, 1, 2]


@requires_ray
@pytest.mark.slow
def test_a_scene_file_missing_on_a_worker_is_one_line(ray_here: None, tmp_path: Path) -> None:
    floor = tmp_path / "floors" / "tiny_copy.yaml"
    floor.parent.mkdir()
    shutil.copy(resources.files("uav_lerobot.scenes") / "data" / "tiny.yaml", floor)
    entry = RecipeEntry(scene=str(floor), expert="reactive", episodes=1, seed=0, time_limit_s=2)
    floor.unlink()  # the driver checked it; the workers will not find it
    with pytest.raises(RayBackendError) as failed:
        _record(tmp_path / "ds", [entry], on_ray=True)
    message = str(failed.value)
    assert "\n" not in message
    assert f"{floor} does not exist on Ray node 127.0.0.1" in message
    assert not (tmp_path / "ds").exists()  # nothing committed: the new dataset is removed


#: Episodes of the interrupted recordings: enough that the resumed run cannot finish them all
#: between its first commit and the Ctrl-C (Ray runs several at once and commits in bursts).
EPISODES = 16


def _cli(root: Path, *extra: str) -> list[str]:
    return [
        UAV_RECORD,
        "--backend=ray",
        "--expert=reactive",
        "--scene=tiny",
        "--repo-id=local/ray",
        f"--root={root}",
        "--seed=0",
        f"--episodes={EPISODES}",
        "--time-limit-s=10",
        "--resume=true",
        "--progress=false",
        *extra,
    ]


def _start(root: Path) -> subprocess.Popen:
    """``uav-record --backend=ray`` in a session of its own (whatever of its Ray outlives a
    kill is ended with the session)."""
    return subprocess.Popen(
        _cli(root), stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )


def _end_session(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):  # nothing of it left
        os.killpg(proc.pid, signal.SIGKILL)


def _wait_committed(proc: subprocess.Popen, root: Path, episodes: int) -> None:
    deadline = time.monotonic() + 180
    while not ((root / PROVENANCE_FILE).is_file() and len(read_sidecar(root)) >= episodes):
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "the recording never got going"
        time.sleep(0.05)


def _seeds(root: Path) -> list[int]:
    return [p["seed"] for p in episode_provenance(root)]


@requires_ray
@pytest.mark.slow
def test_kill9_and_ctrl_c_of_the_driver_keep_the_committed_episodes_and_resume_completes(
    tmp_path: Path,
) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "ds"
    proc = _start(root)
    try:
        _wait_committed(proc, root, 2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        _end_session(proc)
    repair_dataset(root)  # as --resume does first: the kill may have cut a commit short
    saved = LeRobotDataset("local/ray", root=root).num_episodes
    assert 2 <= saved < EPISODES and _seeds(root) == list(range(saved))

    proc = _start(root)  # --resume=true: only the missing seeds
    try:
        _wait_committed(proc, root, saved + 1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        _end_session(proc)
    assert proc.returncode == 130 and b"interrupted" in err, err[-2000:]
    assert not (root / ".uav_commit").exists()  # Ctrl-C waited for the commit to end
    saved = LeRobotDataset("local/ray", root=root).num_episodes
    assert saved < EPISODES and _seeds(root) == list(range(saved))

    done = subprocess.run(_cli(root), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    ds = LeRobotDataset("local/ray", root=root)
    assert ds.num_episodes == EPISODES and len(ds) == EPISODES * 40
    assert _seeds(root) == list(range(EPISODES))


def _refused(argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``uav-record`` on ``argv``; check it exits 2 with one line and writes nothing."""
    root = tmp_path / "ds"
    status = main(["--scene=tiny", f"--root={root}", "--progress=false", *argv])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not root.exists()
    return err


@pytest.mark.parametrize("expert", ["keyboard", "gamepad"])
def test_a_human_pilot_is_refused_on_ray(
    expert: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _refused(["--backend=ray", f"--expert={expert}"], tmp_path, capsys)
    assert f"--backend=ray flies scripted experts only: a {expert} pilot" in err


def test_ray_missing_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(  # as if not installed (ray itself may be loaded by the tests above)
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a)
    )
    err = _refused(["--backend=ray"], tmp_path, capsys)
    assert "pip install 'uav-lerobot[ray]'" in err


@requires_ray
def test_an_unreachable_cluster_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    err = _refused(["--backend=ray", f"--ray.address=127.0.0.1:{port}"], tmp_path, capsys)
    assert f"cannot reach the Ray cluster at 127.0.0.1:{port}" in err
