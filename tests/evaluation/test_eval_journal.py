"""The evaluation journal and ``--resume``: a cut-off ``uav-eval`` run goes on where it stopped
and ends with the results of an uninterrupted one."""

import json
import pickle
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.evaluation.cli import main
from uav_lerobot.evaluation.config import EvalConfig, PolicyArgs, plan_evaluation
from uav_lerobot.evaluation.journal import JOURNAL, EpisodeJournal, JournalError, journal_key
from uav_lerobot.evaluation.pipeline import evaluate

CLI = [sys.executable, "-m", "uav_lerobot.evaluation.cli"]


def _config(out: Path, **kwargs) -> EvalConfig:
    fields = dict(
        policy=PolicyArgs(name="random,frontier"),
        scene="tiny",
        starts=2,
        time_limit_s=20.0,
        workers=1,
        progress=False,
        output_dir=str(out),
    )
    return EvalConfig(**{**fields, **kwargs})


def _entries(path: Path) -> list:
    with path.open("rb") as f:
        pickle.load(f)  # the header
        entries = []
        while True:
            try:
                entries.append(pickle.load(f))
            except EOFError:
                return entries


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """One uninterrupted run (4 episodes) and its output folder."""
    out = tmp_path_factory.mktemp("full")
    return evaluate(plan_evaluation(_config(out))), out


def test_every_finished_episode_is_journaled_in_job_order_with_the_wall_time(full_run):
    result, out = full_run
    entries = _entries(out / JOURNAL)
    assert [o.record.to_dict() for _, o in entries] == [r.to_dict() for r in result.records]
    times = [t for t, _ in entries]
    assert times == sorted(times) and 0.0 < times[-1] <= result.wall_time_s
    assert all(o.recording is None for _, o in entries)


def _cut_off(full_out: Path, out: Path, keep: int) -> None:
    """Leave ``out`` as a run cut off after its first ``keep`` episodes."""
    out.mkdir()
    data = (full_out / JOURNAL).read_bytes()
    with (full_out / JOURNAL).open("rb") as f:
        pickle.load(f)
        for _ in range(keep):
            pickle.load(f)
        end = f.tell()
    (out / JOURNAL).write_bytes(data[:end] + data[end : end + 7])  # and half a frame


def test_resume_runs_only_the_missing_episodes_and_ends_as_an_uninterrupted_run(full_run, tmp_path):
    result, full_out = full_run
    out = tmp_path / "cut"
    _cut_off(full_out, out, keep=2)
    # Mark a journaled episode: the resumed result must take it from the journal, not rerun it.
    with (out / JOURNAL).open("rb") as f:
        header = pickle.load(f)
        entries = [pickle.load(f) for _ in range(2)]
    elapsed, first = entries[0]
    marked = replace(first, record=replace(first.record, rooms_entered=99))
    with (out / JOURNAL).open("wb") as f:
        for frame in (header, (elapsed, marked), entries[1]):
            pickle.dump(frame, f)
        f.write(b"\x80\x04\x95")  # a frame cut short by a kill

    resumed = evaluate(plan_evaluation(_config(out, resume=True)))
    assert resumed.complete
    expected = [r.to_dict() for r in result.records]
    expected[0]["rooms_entered"] = 99
    assert [r.to_dict() for r in resumed.records] == expected
    assert resumed.wall_time_s >= entries[1][0]
    assert resumed.visitation.keys() == result.visitation.keys()
    for key, vmap in result.visitation.items():
        assert np.array_equal(vmap.visited, resumed.visitation[key].visited)
    assert len(_entries(out / JOURNAL)) == 4  # the torn frame was cut away, two were added


def test_resuming_a_finished_run_runs_nothing_and_gives_its_results(full_run, tmp_path):
    result, full_out = full_run
    out = tmp_path / "finished"
    _cut_off(full_out, out, keep=4)
    resumed = evaluate(plan_evaluation(_config(out, resume=True, workers=2)))
    assert resumed.complete
    assert [r.to_dict() for r in resumed.records] == [r.to_dict() for r in result.records]
    assert len(_entries(out / JOURNAL)) == 4


def test_without_resume_a_run_starts_over(full_run, tmp_path):
    _, full_out = full_run
    out = tmp_path / "again"
    _cut_off(full_out, out, keep=3)
    result = evaluate(plan_evaluation(_config(out, starts=1)))
    assert len(result.records) == 2 and len(_entries(out / JOURNAL)) == 2


def test_a_journal_of_other_flags_or_no_journal_is_refused(full_run, tmp_path):
    _, full_out = full_run
    out = tmp_path / "other"
    _cut_off(full_out, out, keep=1)
    with pytest.raises(JournalError, match="other policies, scenes, starts or settings"):
        evaluate(plan_evaluation(_config(out, resume=True, time_limit_s=25.0)))
    (out / JOURNAL).write_bytes(b"not a pickle")
    with pytest.raises(JournalError, match="is not an evaluation journal"):
        EpisodeJournal(out / JOURNAL, "key", resume=True)


def test_the_key_covers_the_settings_and_the_jobs(tmp_path):
    plan = plan_evaluation(_config(tmp_path))
    key = journal_key(plan.run_settings(), plan.jobs)
    assert key == journal_key(plan_evaluation(_config(tmp_path)).run_settings(), plan.jobs)
    assert key != journal_key(replace(plan.run_settings(), seed=1), plan.jobs)
    assert key != journal_key(plan.run_settings(), plan.jobs[:-1])


def test_resume_with_no_journal_runs_everything(tmp_path):
    result = evaluate(plan_evaluation(_config(tmp_path / "new", resume=True, starts=1)))
    assert result.complete and len(result.records) == 2


def test_resume_flag_errors(capsys, tmp_path):
    assert main(["--policy=random", "--resume=true"]) == 2
    assert "--resume needs --output_dir" in capsys.readouterr().err
    args = ["--policy=random", "--resume=true", f"--output-dir={tmp_path}", "--record-repo-id=a/b"]
    assert main([*args, f"--record-root={tmp_path / 'ds'}"]) == 2
    assert "--resume does not go with --record_repo_id" in capsys.readouterr().err


def test_the_cli_resumes_a_cut_off_run(full_run, tmp_path):
    result, full_out = full_run
    out = tmp_path / "cli"
    _cut_off(full_out, out, keep=3)
    args = ["--policy=random,frontier", "--scenes=tiny", "--starts=2", "--time-limit-s=20"]
    proc = subprocess.run(
        [*CLI, *args, "--workers=1", "--resume=true", f"--output-dir={out}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "going on from 3 of 4 episodes" in proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is True
    assert results["episodes"] == json.loads(json.dumps([r.to_dict() for r in result.records]))

    other = subprocess.run(
        [*CLI, *args, "--workers=1", "--seed=1", "--resume=true", f"--output-dir={out}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert other.returncode == 2 and "give the same flags" in other.stderr
