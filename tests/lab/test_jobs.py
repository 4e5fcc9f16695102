"""lab/jobs.py and the tools built on it (lab/run_seeds.py, lab/select_checkpoint.py, the Ray
backend of lab/sweep_shield.py and scripts/reproduce.py), on the local backend and on a Ray of
this machine (loopback only): done jobs are skipped, failures are one line naming the log and
the node, Ctrl-C stops the commands, and Ray gives the local backend's outputs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lab import select_checkpoint
from lab.jobs import Job, JobError, run_jobs
from lab.reproduce import ReproduceConfig, Reproduction
from lab.select_checkpoint import checkpoints, rank
from lab.shield_sweep import BEST_JSON, SWEEP_CSV
from uav_lerobot.evaluation.metrics import EpisodeRecord
from uav_lerobot.evaluation.report import EPISODES_CSV, RESULTS_CSV, write_episodes_csv

REPO = Path(__file__).resolve().parents[2]
WRITE = "import pathlib, sys; pathlib.Path(sys.argv[1]).write_text(sys.argv[2])"


@pytest.fixture
def on_ray(request: pytest.FixtureRequest) -> None:
    """The module's Ray of this machine (skipped without Ray)."""
    pytest.importorskip("ray")
    request.getfixturevalue("ray_here")


@pytest.fixture(params=["local", "ray"])
def backend(request: pytest.FixtureRequest) -> str:
    """Each backend, the Ray one on the module's Ray."""
    if request.param == "ray":
        request.getfixturevalue("on_ray")
    return request.param


def _gcs_address() -> str:
    import ray

    return ray.get_runtime_context().gcs_address


def _writers(tmp_path: Path, cpus: int) -> list[Job]:
    return [
        Job.of(
            [sys.executable, "-c", WRITE, tmp_path / f"out{i}", i],
            tmp_path / "logs" / f"{i}.log",
            tmp_path / f".done{i}",
            cpus,
        )
        for i in range(2)
    ]


def test_jobs_run_once_then_are_skipped(tmp_path: Path, backend: str) -> None:
    jobs = _writers(tmp_path, cpus=4)  # more than the Ray of this machine has: still runs
    assert run_jobs(jobs, backend) == 2
    assert [(tmp_path / f"out{i}").read_text() for i in range(2)] == ["0", "1"]
    assert all(j.done for j in jobs)
    assert (tmp_path / "logs/1.log").read_text().startswith(f"$ {sys.executable} -c ")
    assert run_jobs(jobs, backend) == 0


def test_a_failing_job_is_one_line_naming_its_log(tmp_path: Path, backend: str) -> None:
    failing = Job.of(
        [sys.executable, "-c", "raise SystemExit(3)"], tmp_path / "f.log", tmp_path / ".f"
    )
    with pytest.raises(JobError) as err:
        run_jobs([failing], backend)
    message = str(err.value)
    assert f"failed (exit 3); log {tmp_path / 'f.log'}" in message and "\n" not in message
    assert ("on Ray node 127.0.0.1" in message) == (backend == "ray")
    assert not failing.done


@pytest.mark.usefixtures("on_ray")
def test_a_folder_a_node_cannot_write_is_one_line_naming_the_node(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    unwritable = Job.of([sys.executable, "-c", "pass"], tmp_path / "file/logs/x.log")
    with pytest.raises(JobError, match=r"file/logs is not writable on Ray node 127\.0\.0\.1 "):
        run_jobs([unwritable], "ray")


def _seeds_cli(out: Path, *args: str) -> list[str]:
    return [sys.executable, str(REPO / "lab/run_seeds.py"), f"--output_dir={out}", *args]


def test_ctrl_c_stops_every_running_command(tmp_path: Path, backend: str) -> None:
    out = tmp_path / "seeds"
    where = ["--backend=ray", f"--ray.address={_gcs_address()}"] if backend == "ray" else []
    sleep = [sys.executable, "-c", "import time; time.sleep(120)"]
    proc = subprocess.Popen(
        _seeds_cli(out, "--seeds=0,1", *where, "--", *sleep),
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    started = 1 if backend == "local" else 2  # one after another, or both at once
    deadline = time.monotonic() + 60
    while len(list(out.glob("seed*.log"))) < started and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == [
        "run_seeds: interrupted; the same command goes on with the seeds left"
    ]
    time.sleep(0.5)
    alive = [p for p in Path("/proc").glob("[0-9]*/cmdline") if str(out) in _cmdline(p)]
    assert not alive, "a command outlived its job"
    assert not list(out.glob(".seed*.done"))


def _cmdline(path: Path) -> str:
    try:
        return path.read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_each_seed_gets_its_flags_and_a_seed_cut_off_starts_again(tmp_path: Path) -> None:
    out = tmp_path / "seeds"
    echo = [sys.executable, "-c", "import sys; print(sys.argv[1:])", "--steps=3"]
    (out / "seed1").mkdir(parents=True)  # cut off: no marker
    (out / "seed1/partial").write_text("")
    done = subprocess.run(
        _seeds_cli(out, "--seeds=0,1", "--", *echo), capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    log = (out / "seed1.log").read_text()
    assert f"['--steps=3', '--seed=1', '--output_dir={out / 'seed1'}']" in log
    assert not (out / "seed1").exists()  # removed before it ran again
    again = subprocess.run(
        _seeds_cli(out, "--seeds=0,1", "--", *echo), capture_output=True, text=True
    )
    assert "2 seeds (0 run now)" in again.stdout
    refused = subprocess.run(
        _seeds_cli(out, "--", *echo, "--seed=4"), capture_output=True, text=True
    )
    assert refused.returncode == 2
    assert refused.stderr.strip().splitlines() == [
        "run_seeds: error: the command must not set --seed or --output_dir: set per seed"
    ]


def _tables(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in (EPISODES_CSV, RESULTS_CSV)}


@pytest.mark.slow
@pytest.mark.usefixtures("on_ray")
def test_reproduce_on_ray_submits_evaluations_and_sweeps_with_the_local_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = ["--policy=random", "--scenes=tiny", "--starts=1", "--time_limit_s=10", "--workers=1"]
    grid += ["--held_turns=0,0.15", "--turn_rooms=0"]
    outputs = {}
    for backend in ("local", "ray"):
        # On Ray, the jobs go to the Ray of this test module (connected, as main would).
        cfg = ReproduceConfig(tmp_path / backend, preset="quick", workers=1, backend=backend)
        repro = Reproduction(cfg)
        with repro.together():  # two evaluations at once on Ray
            for policy in ("random", "frontier"):
                repro.evaluate(repro.out / policy, [f"--policy={policy}"])
        repro.sweep(repro.out / "sweep", grid)  # a Ray driver itself, on this Ray
        sweep = repro.out / "sweep"
        outputs[backend] = {
            **{p: _tables(repro.out / p) for p in ("random", "frontier")},
            "sweep": {n: (sweep / n).read_text() for n in (SWEEP_CSV, BEST_JSON)},
        }
    shown = capsys.readouterr().out
    assert f"--backend=ray --ray.address={_gcs_address()}" in shown
    assert outputs["ray"] == outputs["local"]


def _episode(start: int, success: bool, coverage: float, collided: bool) -> EpisodeRecord:
    return EpisodeRecord(
        policy="p",
        scene="gen:301",
        start_index=start,
        start_pose=(2.0, 3.0, 0.0),
        seed=start,
        coverage=coverage,
        time_s=500.0,
        collided=collided,
        success=success,
        steps=2000,
        episode_return=1.0,
        rooms_entered=3,
        termination="collision" if collided else "success" if success else "timeout",
        coverage_at={300.0: 40.0},
        auc=50.0,
    )


def test_checkpoints_are_found_in_training_order_and_ranked_by_the_finetune_rule(
    tmp_path: Path,
) -> None:
    run = tmp_path / "run"
    for steps in ("000000400", "000000300", "000000200", "000000100", "last", "best"):
        (run / "checkpoints" / steps / "pretrained_model").mkdir(parents=True)
    found = checkpoints(run)
    assert list(found) == [100, 200, 300, 400]
    with pytest.raises(ValueError, match="holds no checkpoints"):
        checkpoints(tmp_path / "nowhere")
    episodes = {
        100: [_episode(0, True, 85.0, False), _episode(1, False, 60.0, True)],
        200: [_episode(0, True, 85.0, False), _episode(1, False, 60.0, False)],
        300: [_episode(0, False, 99.0, False), _episode(1, False, 99.0, False)],
        400: [_episode(0, True, 85.0, False), _episode(1, False, 60.0, False)],  # ties 200
    }
    for steps, records in episodes.items():
        (tmp_path / "out" / str(steps)).mkdir(parents=True)
        write_episodes_csv(records, tmp_path / "out" / str(steps) / EPISODES_CSV)
    assert [steps for steps, _ in rank(found, tmp_path / "out")] == [200, 400, 100, 300]


@pytest.mark.slow
@pytest.mark.usefixtures("on_ray")
def test_select_checkpoint_evaluates_each_checkpoint_left_as_a_task_and_keeps_its_settings(
    tmp_path: Path, make_bc_checkpoint, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    out = run / "checkpoint_selection"
    make_bc_checkpoint("O4", run / "checkpoints/000000200/pretrained_model")
    (run / "checkpoints/000000100/pretrained_model").mkdir(parents=True)  # evaluated before:
    (out / "100").mkdir(parents=True)
    write_episodes_csv([_episode(0, True, 85.0, False)], out / "100" / EPISODES_CSV)
    (out / ".100.done").write_text("")
    cli = [sys.executable, str(REPO / "lab/select_checkpoint.py"), f"--run_dir={run}"]
    cli += ["--scenes=tiny", "--time_limit_s=10", "--workers=1", "--starts=1"]
    cli += ["--backend=ray", f"--ray.address={_gcs_address()}"]
    done = subprocess.run(cli, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("$ ") == 1 and "checkpoints/000000200/pretrained_model" in done.stdout
    assert (out / ".200.done").is_file()
    best = json.loads((out / "best.json").read_text())
    assert best["env_steps"] == 100  # its one success beats the untrained checkpoint
    assert best["rule"] == "most successes, then fewest collisions, then most coverage"
    assert len((out / "selection.csv").read_text().splitlines()) == 3
    # Other settings into the same folder are refused before anything runs (in-process).
    assert select_checkpoint.main([*cli[2:6], "--starts=2"]) == 2
    assert "(its starts differ)" in capsys.readouterr().err
