"""Start-for-start comparison of uav-eval runs: the episodes.csv round trip, pairing, the
paired statistics and their laws, and lab/compare_evals.py on committed result files."""

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from lab.paired import (
    compare_paired,
    load_run,
    markdown_comparison,
    metric_value,
    pair_runs,
    summarize_side,
)
from uav_lerobot.evaluation.metrics import EpisodeRecord
from uav_lerobot.evaluation.report import read_episodes_csv, write_episodes_csv

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "docs/results"


def _episode(scene: str, start: int, success: bool, coverage: float, **kw) -> EpisodeRecord:
    return EpisodeRecord(
        policy=kw.get("policy", "p"),
        scene=scene,
        start_index=start,
        start_pose=(2.0, 10.5, 0.5 * start),
        seed=kw.get("seed", 1000 + start),
        coverage=coverage,
        time_s=kw.get("time_s", 400.0 if success else 1500.0),
        collided=kw.get("collided", False),
        success=success,
        steps=1600,
        episode_return=12.5,
        rooms_entered=4,
        termination="success" if success else "timeout",
        coverage_at={60.0: coverage / 3, 300.0: coverage / 2, 1500.0: coverage},
        auc=coverage * 0.8,
        shield_interventions=kw.get("shield_interventions"),
        stalled_s=kw.get("stalled_s", 0.0),
    )


def test_episodes_csv_reads_back_what_was_written(tmp_path: Path) -> None:
    records = [
        _episode("test_A", 0, True, 80.123456789, shield_interventions=12),
        _episode("test_B", 3, False, 27.1, collided=True, stalled_s=893.5),
    ]
    write_episodes_csv(records, tmp_path / "episodes.csv")
    assert read_episodes_csv(tmp_path / "episodes.csv") == records


def test_a_run_compared_with_itself_gains_and_loses_nothing() -> None:
    run = [_episode("A", i, i % 3 != 0, 60.0 + i) for i in range(6)]
    paired = compare_paired(pair_runs([run], [run]))
    assert paired.n_pairs == 6 and paired.gained == {} and paired.lost == {}
    assert paired.both_failed == 2
    for d in paired.differences.values():
        assert d.mean == 0.0 and d.ci95 == (0.0, 0.0)


def test_gains_losses_and_the_mean_difference_are_counted_per_start() -> None:
    base = [_episode("A", 0, True, 80.0), _episode("A", 1, False, 50.0)]
    other = [_episode("A", 0, False, 70.0), _episode("A", 1, True, 80.0)]
    base.append(_episode("B", 0, True, 81.0))
    other.append(_episode("B", 0, True, 84.0))
    paired = compare_paired(pair_runs([base], [other]), metrics=["coverage", "success"])
    assert paired.gained == {"A": 1} and paired.lost == {"A": 1} and paired.both_failed == 0
    diffs = [-10.0, 30.0, 3.0]
    mean = sum(diffs) / 3
    sd = math.sqrt(sum((d - mean) ** 2 for d in diffs) / 2)
    cov = paired.differences["coverage"]
    assert cov.mean == pytest.approx(mean)
    half = 1.96 * sd / math.sqrt(3)
    assert cov.ci95 == pytest.approx((mean - half, mean + half))
    assert paired.differences["success"].mean == pytest.approx(0.0)


@given(
    st.lists(
        st.tuples(st.booleans(), st.floats(0, 100), st.booleans(), st.floats(0, 100)),
        min_size=2,
        max_size=20,
    )
)
def test_swapping_the_sides_swaps_gains_and_losses_and_negates_differences(rows) -> None:
    base = [_episode("A", i, s, c) for i, (s, c, _, _) in enumerate(rows)]
    other = [_episode("A", i, s, c) for i, (_, _, s, c) in enumerate(rows)]
    forward = compare_paired(pair_runs([base], [other]))
    backward = compare_paired(pair_runs([other], [base]))
    assert forward.gained == backward.lost and forward.lost == backward.gained
    assert forward.both_failed == backward.both_failed
    for m, d in forward.differences.items():
        assert backward.differences[m].mean == pytest.approx(-d.mean, abs=1e-9)


def test_pooled_sides_pair_their_runs_one_to_one() -> None:
    seed0 = [_episode("A", 0, True, 80.0), _episode("A", 1, True, 80.0)]
    seed1 = [_episode("A", 0, False, 40.0), _episode("A", 1, True, 80.0)]
    pooled = compare_paired(pair_runs([seed0, seed1], [seed1, seed0]))
    assert pooled.n_pairs == 4 and pooled.gained == {"A": 1} and pooled.lost == {"A": 1}
    side = summarize_side("both", [seed0, seed1])
    assert side.overall.n_episodes == 4 and side.overall.success.rate == 75.0
    assert side.median_success_time_s == 400.0
    with pytest.raises(ValueError, match="one to one"):
        pair_runs([seed0, seed1], [seed0])


def test_only_the_starts_both_sides_ran_are_paired() -> None:
    base = [_episode("A", i, True, 80.0) for i in range(4)]
    other = [_episode("A", i, True, 80.0) for i in range(2, 6)]
    assert [x.start_index for x, _ in pair_runs([base], [other])] == [2, 3]
    with pytest.raises(ValueError, match="share no"):
        pair_runs([base[:2]], [other[2:]])


def test_a_start_that_differs_between_runs_is_refused() -> None:
    base = [_episode("A", 0, True, 80.0)]
    with pytest.raises(ValueError, match="same uav-eval --seed"):
        pair_runs([base], [[replace(base[0], seed=7)]])
    with pytest.raises(ValueError, match="appears twice"):
        pair_runs([base * 2], [base])


def test_metrics_are_looked_up_by_name() -> None:
    e = _episode("A", 0, True, 80.0)
    assert metric_value(e, "coverage_at_300s") == 40.0
    assert metric_value(e, "success") == 100.0 and metric_value(e, "return") == 12.5
    with pytest.raises(ValueError, match="coverage_at_60s, coverage_at_300s"):
        metric_value(e, "coverage_at_120s")
    with pytest.raises(ValueError, match="unknown metric"):
        metric_value(e, "speed")


def test_load_run_wants_one_policy_in_an_existing_run(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no episodes.csv"):
        load_run(tmp_path)
    write_episodes_csv(
        [_episode("A", 0, True, 80.0, policy="bc"), _episode("A", 0, True, 80.0, policy="sac")],
        tmp_path / "episodes.csv",
    )
    with pytest.raises(ValueError, match="several policies"):
        load_run(tmp_path)


def test_the_markdown_names_both_sides_and_every_scene() -> None:
    base = [_episode("A", 0, True, 80.0), _episode("B", 0, False, 30.0)]
    other = [_episode("A", 0, True, 82.0), _episode("B", 0, True, 81.0)]
    text = markdown_comparison(
        summarize_side("bc", [base]),
        summarize_side("bc+sac", [other]),
        compare_paired(pair_runs([base], [other])),
    )
    assert "| bc | 2 | 50.0 % (1/2)" in text and "| bc+sac | 2 | 100.0 % (2/2)" in text
    assert "success % (A / B)" in text and "| +1 (B 1) | −0 | 0 |" in text


def _compare(*args: str) -> subprocess.CompletedProcess[str]:
    script = REPO / "lab/compare_evals.py"
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, check=False
    )


def test_the_script_reproduces_the_published_second_seed_comparison() -> None:
    seed0 = RESULTS / "shield_turn_room/eval60_bc_sac_turn_held_room0"
    seed1 = RESULTS / "seed1/eval_bc_sac_turn_room"
    out = _compare(str(seed0), str(seed1), "--base-label=seed 0", "--other-label=seed 1")
    assert out.returncode == 0, out.stderr
    # The figures docs/results/seed1/README.md gives for these two runs.
    assert "| seed 0 | 180 | 92.2 % (166/180) [87.4, 95.3] | 90.0 / 98.3 / 88.3 |" in out.stdout
    assert "| seed 1 | 180 | 85.6 % (154/180) [79.7, 89.9] | 70.0 / 100.0 / 86.7 |" in out.stdout
    assert "| +9 (test_A 4, test_B 1, test_C 4) | −21 (test_A 16, test_C 5) | 5 |" in out.stdout
    assert "-0.9 [-2.3, +0.6] | -0.9 [-2.7, +0.8] | -3.0 [-6.2, +0.3] |" in out.stdout


def test_parts_joined_with_plus_make_one_run(tmp_path: Path) -> None:
    for name, scene in (("a", "gen:201"), ("b", "gen:202")):
        (tmp_path / name).mkdir()
        write_episodes_csv([_episode(scene, 0, True, 80.0)], tmp_path / name / "episodes.csv")
    run = load_run(f"{tmp_path / 'a'}+{tmp_path / 'b'}")
    assert [r.scene for r in run] == ["gen:201", "gen:202"]


def test_the_script_pools_two_seeds_on_the_held_out_floors() -> None:
    folder = RESULTS / "shield_turn_room"
    seed0 = f"{folder / 'gen_bc_sac_turn_held_room0'}+{folder / 'gen2_bc_sac_turn_held_room0'}"
    seed1 = str(RESULTS / "seed1/gen_bc_sac_turn_room")
    out = _compare(seed0, seed1, "--base-label=seed 0", "--other-label=seed 1")
    assert out.returncode == 0, out.stderr
    # docs/results/seed1/README.md: 89.2 % and 97.5 %, +12 / -2 paired.
    assert "| seed 0 | 120 | 89.2 % (107/120) [82.3, 93.6]" in out.stdout
    assert "| seed 1 | 120 | 97.5 % (117/120) [92.9, 99.1]" in out.stdout
    assert "| +12 " in out.stdout and "| −2 " in out.stdout


def test_the_script_exits_2_with_a_message_on_bad_input(tmp_path: Path) -> None:
    out = _compare(str(tmp_path), str(tmp_path))
    assert out.returncode == 2 and "no episodes.csv" in out.stderr
