"""``uav-eval --backend=ray`` on a Ray of this machine (loopback only, 2 CPUs): the outputs equal
the local backend's byte for byte, the journal and ``--resume`` work across backends, a worker
without a scene file fails in one line, and bad input is refused before anything is written."""

import importlib.util
import pickle
import re
import shutil
import socket
import subprocess
import sys
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import pytest

from uav_lerobot.evaluation import cli
from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, RayArgs, plan_evaluation
from uav_lerobot.evaluation.journal import JOURNAL
from uav_lerobot.evaluation.pipeline import evaluate, write_outputs
from uav_lerobot.evaluation.ray_backend import execute_on_ray
from uav_lerobot.evaluation.report import EPISODES_CSV, RESULTS_CSV, RESULTS_MD
from uav_lerobot.ray_cluster import RayBackendError
from uav_lerobot.testing.cli import interrupt_when_running

requires_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="ray is not installed (pip install 'uav-lerobot[ray]')",
)
CLI = [sys.executable, "-m", "uav_lerobot.evaluation.cli"]
#: Two policies x two starts of the tiny scene, 20 s episodes: a few seconds of flight.
FLAGS = ["--policy=random,frontier", "--scene=tiny", "--starts=2", "--time-limit-s=20"]


def _config(output_dir: Path, **kwargs: object) -> EvalConfig:
    """:data:`FLAGS` as a config, in-process (``workers=1``) on the local backend."""
    fields: dict[str, object] = {
        "policy": PolicyArgs(name="random,frontier"),
        "scene": "tiny",
        "starts": 2,
        "time_limit_s": 20.0,
        "workers": 1,
        "output_dir": str(output_dir),
        "progress": False,
    }
    return EvalConfig(**{**fields, **kwargs})


def _tables(folder: Path) -> dict[str, bytes]:
    """episodes.csv, results.csv and results.md without its wall-time sentence."""
    md = (folder / RESULTS_MD).read_bytes()
    return {
        EPISODES_CSV: (folder / EPISODES_CSV).read_bytes(),
        RESULTS_CSV: (folder / RESULTS_CSV).read_bytes(),
        RESULTS_MD: re.sub(rb" episodes in \d+ s wall time\.", b" episodes.", md, count=1),
    }


def _keep_first(journal: Path, n: int) -> None:
    """Cut ``journal`` after its first ``n`` episodes, as a kill would."""
    with journal.open("rb") as f:
        entries = [pickle.load(f) for _ in range(n + 1)]
    with journal.open("wb") as f:
        for entry in entries:
            pickle.dump(entry, f)


def _journal_entries(journal: Path) -> int:
    n = -1  # the header
    with journal.open("rb") as f:
        while True:
            try:
                pickle.load(f)
            except EOFError:
                return n
            n += 1


@requires_ray
@pytest.mark.slow
def test_ray_episodes_equal_the_local_ones_and_resume_from_a_local_journal(
    ray_here: None, tmp_path: Path
) -> None:
    local = plan_evaluation(_config(tmp_path / "local"))
    write_outputs(evaluate(local))
    # A cut-off local run goes on on Ray: the journal's key does not depend on the backend.
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    shutil.copy(tmp_path / "local" / JOURNAL, resumed / JOURNAL)
    _keep_first(resumed / JOURNAL, 2)
    plan = plan_evaluation(_config(resumed, backend="ray", resume=True))
    result = evaluate(plan, execute_on_ray)
    write_outputs(result)
    assert result.complete and len(result.records) == 4
    assert _journal_entries(resumed / JOURNAL) == 4  # the driver journalled the two Ray ran
    assert _tables(resumed) == _tables(tmp_path / "local")
    # And a whole run on Ray, recording order (in job order) included.
    fresh = plan_evaluation(_config(tmp_path / "fresh", backend="ray"))
    write_outputs(evaluate(fresh, execute_on_ray))
    assert _tables(tmp_path / "fresh") == _tables(tmp_path / "local")


@requires_ray
@pytest.mark.slow
def test_ray_workers_load_a_checkpoint_from_a_relative_path(
    ray_here: None,
    tmp_path: Path,
    make_bc_checkpoint: Callable[..., Path],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    make_bc_checkpoint("O4", tmp_path / "bc" / "pretrained_model")
    monkeypatch.chdir(tmp_path)  # the Ray workers' working folder is not this one
    policy = PolicyArgs(path="bc/pretrained_model")
    local = plan_evaluation(_config(tmp_path / "local", policy=policy, starts=1))
    write_outputs(evaluate(local))
    plan = plan_evaluation(_config(tmp_path / "ray", policy=policy, starts=1, backend="ray"))
    write_outputs(evaluate(plan, execute_on_ray))
    assert _tables(tmp_path / "ray") == _tables(tmp_path / "local")


@requires_ray
@pytest.mark.slow
def test_a_scene_file_missing_on_a_worker_is_one_line(ray_here: None, tmp_path: Path) -> None:
    floor = tmp_path / "floors" / "tiny_copy.yaml"
    floor.parent.mkdir()
    shutil.copy(resources.files("uav_lerobot.scenes") / "data" / "tiny.yaml", floor)
    plan = plan_evaluation(_config(tmp_path / "out", backend="ray", scene=str(floor)))
    floor.unlink()  # the driver read it; the workers will not find it
    with pytest.raises(RayBackendError) as failed:
        evaluate(plan, execute_on_ray)
    message = str(failed.value)
    assert "\n" not in message
    assert f"{floor} does not exist on Ray node 127.0.0.1" in message
    assert "must be at the same paths on every node" in message


@requires_ray
@pytest.mark.slow
def test_the_cli_starts_a_ray_of_its_own_and_writes_what_the_local_backend_writes(
    tmp_path: Path,
) -> None:
    runs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        proc = subprocess.run(
            [*CLI, *FLAGS, f"--backend={backend}", f"--output-dir={out}", "--progress=true"],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert proc.returncode == 0, proc.stderr
        assert "episodes: 100%" in proc.stderr  # the progress bar
        runs[backend] = _tables(out)
    assert "on Ray (this machine, 2 CPUs)" in proc.stderr
    assert runs["ray"] == runs["local"]


@requires_ray
@pytest.mark.slow
def test_ctrl_c_cancels_the_tasks_and_keeps_the_finished_episodes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["--policy=random,frontier", "--scene=test_A", "--starts=20", "--time-limit-s=300"]
    returncode, err = interrupt_when_running(
        [*CLI, *args, "--backend=ray", f"--output-dir={out}"], 40
    )
    assert returncode == 130, err
    match = re.search(r"interrupted after (\d+) of 40 episodes", err)
    assert match and "Traceback" not in err, err
    assert _journal_entries(out / JOURNAL) == int(match.group(1)) >= 1


def _refused(argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``uav-eval`` on ``argv``; check it exits 2 with one line and writes nothing."""
    out = tmp_path / "out"
    status = cli.main([*FLAGS, f"--output-dir={out}", "--progress=false", *argv])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()
    return err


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


@requires_ray
@pytest.mark.slow
def test_a_port_that_never_answers_as_ray_is_given_up_on_in_time(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        address = f"127.0.0.1:{s.getsockname()[1]}"
        proc = subprocess.run(
            [
                *CLI,
                *FLAGS,
                "--backend=ray",
                f"--ray.address={address}",
                "--ray.connect_timeout_s=2",
                f"--output-dir={tmp_path / 'out'}",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert proc.returncode == 2, proc.stderr
    assert f"uav-eval: error: no Ray cluster answered at {address} within 2 s" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_the_plan_checks_the_ray_flags(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="--ray.address needs --backend=ray"):
        plan_evaluation(_config(tmp_path, ray=RayArgs(address="auto")))
    with pytest.raises(ValueError, match="--backend must be one of local, ray"):
        plan_evaluation(_config(tmp_path, backend="dask"))
