"""The thesis's metrics on synthetic episodes: means, stds, rates, intervals, coverage at times."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_lerobot.evaluation.metrics import (
    EpisodeRecord,
    coverage_curve_stats,
    mean_stat,
    rate_stat,
    report_times,
    spearman_rho,
    stalled_time,
    summarize,
    wilson_interval,
)


def _record(coverage: float, time_s: float, collided: bool, success: bool, **kw) -> EpisodeRecord:
    termination = "collision" if collided else ("success" if success else "timeout")
    return EpisodeRecord(
        policy=kw.get("policy", "p"),
        scene="tiny",
        start_index=kw.get("start", 0),
        start_pose=(1.0, 2.0, 0.0),
        seed=0,
        coverage=coverage,
        time_s=time_s,
        collided=collided,
        success=success,
        steps=int(time_s * 4),
        episode_return=kw.get("ret", 1.0),
        rooms_entered=1,
        termination=termination,
        coverage_at=kw.get("at", {60.0: coverage / 2, 1500.0: coverage}),
        auc=kw.get("auc", coverage / 2),
        past_goal=kw.get("past_goal", False),
        time_to_goal_s=kw.get("time_to_goal_s"),
    )


def test_mean_stat_uses_the_sample_std_and_normal_interval():
    s = mean_stat([80.0, 90.0, 50.0, 20.0])
    assert s.mean == pytest.approx(60.0)
    assert s.std == pytest.approx(math.sqrt(1000.0))  # ddof=1
    half = 1.96 * math.sqrt(1000.0) / 2.0
    assert s.ci95 == pytest.approx((60.0 - half, 60.0 + half))


def test_mean_stat_of_one_value_has_zero_spread():
    s = mean_stat([42.0])
    assert (s.mean, s.std, s.ci95) == (42.0, 0.0, (42.0, 42.0))
    with pytest.raises(ValueError):
        mean_stat([])


def test_wilson_interval_matches_reference_values():
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)
    for bad in ((1, 0), (-1, 5), (6, 5)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


def test_rate_stat_is_a_percentage_with_a_wilson_interval():
    r = rate_stat([True] * 8 + [False] * 2)
    assert r.rate == pytest.approx(80.0)
    assert r.ci95 == pytest.approx((49.02, 94.33), abs=1e-2)


def test_coverage_at_times_holds_the_final_value_after_the_episode():
    # Coverage after 0, 1, 2, 3 steps of 1 s; the episode ends at t = 3 s.
    at, auc = coverage_curve_stats([0.0, 10.0, 20.0, 30.0], 1.0, 10.0, [0.5, 1, 2.5, 3, 7, 10])
    assert at == {0.5: 0.0, 1.0: 10.0, 2.5: 20.0, 3.0: 30.0, 7.0: 30.0, 10.0: 30.0}
    # [0,1): 0, [1,2): 10, [2,3): 20, [3,10): 30 held -> (0 + 10 + 20 + 7 * 30) / 10.
    assert auc == pytest.approx(24.0)


def test_auc_handles_a_limit_between_steps_and_curves_past_it():
    _, auc = coverage_curve_stats([10.0, 20.0], 1.0, 2.5, [])
    assert auc == pytest.approx((10.0 + 20.0 + 0.5 * 20.0) / 2.5)
    _, auc = coverage_curve_stats([10.0, 20.0, 30.0, 90.0], 1.0, 2.0, [])
    assert auc == pytest.approx(15.0)  # steps past the limit do not count
    at, auc = coverage_curve_stats([50.0], 0.25, 1500.0, [60.0])
    assert at == {60.0: 50.0} and auc == pytest.approx(50.0)


def test_stalled_time_counts_the_steps_after_the_last_gain():
    assert stalled_time([0.0, 10.0, 20.0], 0.25) == 0.0  # ended on a gain
    assert stalled_time([0.0, 10.0, 20.0, 20.0, 20.0], 0.25) == 0.5
    assert stalled_time([5.0, 5.0, 5.0], 1.0) == 2.0  # never gained after the first scan
    assert stalled_time([5.0], 1.0) == 0.0
    with pytest.raises(ValueError, match="empty"):
        stalled_time([], 1.0)


def test_coverage_at_policy_rate_steps_uses_exact_step_counts():
    coverages = [float(k) for k in range(241)]  # 240 steps of 0.25 s = 60 s
    at, _ = coverage_curve_stats(coverages, 0.25, 1500.0, [59.99, 60.0])
    assert at == {59.99: 239.0, 60.0: 240.0}


def test_report_times_keeps_times_within_the_limit_and_adds_it():
    assert report_times([60, 300, 600, 900, 1500], 1500) == (60.0, 300.0, 600.0, 900.0, 1500.0)
    assert report_times([60, 300, 600], 30) == (30.0,)
    assert report_times([600, 60, 60], 700) == (60.0, 600.0, 700.0)


def test_summarize_reports_the_thesis_metrics():
    records = [
        _record(80.0, 100.0, False, True, ret=10.0),
        _record(90.0, 200.0, False, True, ret=20.0),
        _record(50.0, 300.0, True, False, ret=-5.0),
        _record(20.0, 1500.0, False, False, ret=0.0),
    ]
    s = summarize(records)
    assert s.n_episodes == 4
    assert s.coverage.mean == pytest.approx(60.0)
    assert s.coverage.std == pytest.approx(math.sqrt(1000.0))
    assert s.time.mean == pytest.approx(525.0)
    assert s.collision.rate == pytest.approx(25.0)
    assert s.success.rate == pytest.approx(50.0)
    assert s.success.ci95 == pytest.approx(tuple(100 * v for v in wilson_interval(2, 4)))
    assert s.timeout_rate == pytest.approx(25.0)
    assert s.coverage_at == pytest.approx({60.0: 30.0, 1500.0: 60.0})
    assert s.auc.mean == pytest.approx(30.0)
    assert s.return_mean == pytest.approx(6.25)
    d = s.to_dict()
    for key in (
        "coverage_mean",
        "coverage_std",
        "time_mean",
        "time_std",
        "collision_rate",
        "success_rate",
        "coverage_at",
        "auc",
        "coverage_ci95",
        "time_ci95",
        "collision_ci95",
        "success_ci95",
        "auc_ci95",
        "n_episodes",
    ):
        assert key in d
    assert d["coverage_at"] == {"60": 30.0, "1500": 60.0}
    with pytest.raises(ValueError):
        summarize([])


def test_the_time_to_the_goal_averages_the_episodes_flown_past_it_that_reached_it():
    def past(coverage: float, time_s: float, collided: bool, to_goal: float | None):
        return _record(
            coverage, time_s, collided, to_goal is not None, past_goal=True, time_to_goal_s=to_goal
        )

    s = summarize([past(95.0, 1500.0, False, 300.0), past(90.0, 700.0, True, 500.0)])
    assert s.time_to_goal.mean == pytest.approx(400.0)
    assert s.time_to_goal.std == pytest.approx(math.sqrt(20000.0))
    d = s.to_dict()
    assert d["time_to_goal_mean"] == pytest.approx(400.0) and len(d["time_to_goal_ci95"]) == 2
    none = summarize([past(40.0, 1500.0, False, None)]).to_dict()
    assert none["time_to_goal_mean"] is None and none["time_to_goal_ci95"] == [None, None]
    assert past(40.0, 1500.0, False, None).to_dict()["time_to_goal_s"] is None
    # Episodes that end at the goal report no time to it: their time_s is that time.
    ended = _record(80.0, 100.0, False, True)
    assert "time_to_goal_s" not in ended.to_dict() and "past_goal" not in ended.to_dict()
    assert not any(k.startswith("time_to_goal") for k in summarize([ended]).to_dict())


def test_episode_record_to_dict_is_json_ready():
    d = _record(80.0, 100.0, False, True).to_dict()
    assert d["return"] == 1.0 and "episode_return" not in d
    assert d["start_pose"] == [1.0, 2.0, 0.0]
    assert d["coverage_at"] == {"60": 40.0, "1500": 80.0}


_distinct = st.lists(st.integers(-1000, 1000), min_size=2, max_size=12, unique=True)


@given(_distinct)
def test_spearman_is_one_with_any_increasing_map_and_minus_one_with_a_decreasing_one(
    x: list[int],
) -> None:
    assert spearman_rho(x, [v**3 + 2 * v for v in x]) == pytest.approx(1.0)
    assert spearman_rho(x, [-(v**3) - 5 for v in x]) == pytest.approx(-1.0)


@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), min_size=2, max_size=12))
def test_spearman_is_symmetric_and_bounded_or_nan_for_a_constant_side(
    pairs: list[tuple[int, int]],
) -> None:
    x, y = [a for a, _ in pairs], [b for _, b in pairs]
    rho = spearman_rho(x, y)
    if len(set(x)) == 1 or len(set(y)) == 1:
        assert math.isnan(rho)
    else:
        assert -1.0 - 1e-12 <= rho <= 1.0 + 1e-12
        assert spearman_rho(y, x) == pytest.approx(rho)


def test_spearman_matches_hand_computed_values_with_and_without_ties() -> None:
    # The full ablation's mean coverages against the thesis's (README): sum d^2 = 38 of 6.
    ours = [15.8, 25.2, 16.1, 18.0, 29.9, 27.1]
    thesis = [33.7, 13.9, 13.7, 48.8, 19.7, 15.1]
    assert spearman_rho(ours, thesis) == pytest.approx(1 - 6 * 38 / (6 * 35))
    # Ties share their average rank (2.5, 2.5): Pearson of the ranks, 4.5 / sqrt(4.5 * 5).
    assert spearman_rho([1, 2, 2, 3], [1, 2, 3, 4]) == pytest.approx(4.5 / math.sqrt(22.5))
    with pytest.raises(ValueError, match="equal-length"):
        spearman_rho([1, 2], [1, 2, 3])
