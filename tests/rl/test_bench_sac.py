"""``scripts/bench_sac.py`` runs end to end on a tiny budget and writes its figures as JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "scripts" / "bench_sac.py"
KEYS = {
    "updates_per_s",
    "baseline_updates_per_s",
    "speedup",
    "batch_size",
    "updates_per_env_step",
    "hours_per_1M_env_steps",
    "device",
}


def _bench(*flags: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(BENCH), *flags], capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
def test_the_bench_compares_both_layouts_in_one_run_and_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    tiny = ["--rounds=1", "--updates=1", "--batch-size=64", "--num-envs=4"]
    tiny += ["--collect-steps=80", "--loop-steps=80"]
    run = _bench(*tiny, f"--json={out}")
    assert run.returncode == 0, run.stderr
    figures = json.loads(out.read_text())
    assert set(figures) >= KEYS
    assert figures["batch_size"] == 64 and figures["updates_per_env_step"] == 0.25
    assert figures["speedup"] == pytest.approx(
        figures["updates_per_s"] / figures["baseline_updates_per_s"]
    )
    assert figures["updates_per_s"] > 0 and figures["hours_per_1M_env_steps"] > 0
    # The projection is the timed loop's own rate: 1M env steps at loop_env_steps_per_s.
    assert figures["hours_per_1M_env_steps"] == pytest.approx(
        1e6 / figures["loop_env_steps_per_s"] / 3600
    )
    assert figures["device"].startswith("cpu")
    assert "projected" in run.stdout and "machine:" in run.stdout


@pytest.mark.parametrize(
    ("flag", "message"),
    [
        ("--rounds=0", "--rounds must be > 0"),
        ("--loop-steps=0", "--loop-steps must be > 0"),
        ("--device=tpu", "--device='tpu': use cpu"),
    ],
)
def test_the_bench_refuses_bad_input_in_one_line(flag: str, message: str) -> None:
    run = _bench(flag)
    assert run.returncode == 2
    assert message in run.stderr and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
