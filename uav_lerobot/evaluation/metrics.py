"""Evaluation metrics exactly as the thesis reports them, plus coverage-vs-time statistics.

Per group of episodes (one policy on one scene): area coverage mean and std (%), episode time
mean and std (s, until collision, timeout or success), collision rate (%), success rate (% of
episodes whose coverage reached 80 %), coverage at fixed times, the area under the
coverage-vs-time curve normalised by the time limit, the time to the goal (s, over the episodes
that reached it), and 95 % confidence intervals (normal approximation for means, Wilson score
intervals for rates).

Conventions: coverages and rates are percentages; ``std`` is the sample standard deviation
(``ddof=1``, 0 for a single episode). An episode's coverage curve is piecewise constant: the
coverage after step ``k`` holds over ``[k*dt, (k+1)*dt)``, and after the episode ends its final
coverage holds until the time limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

#: z-score of a two-sided 95 % interval.
Z95 = 1.96
#: Default times (s) at which the mean coverage is reported.
DEFAULT_COVERAGE_TIMES: tuple[float, ...] = (60.0, 300.0, 600.0, 900.0, 1500.0)


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluation episode: where it started and how it ended."""

    policy: str
    scene: str
    start_index: int
    start_pose: tuple[float, float, float]  # x (m), y (m), yaw (rad)
    seed: int
    coverage: float  # final area coverage (when the episode ended), %
    time_s: float  # until collision, timeout or success
    collided: bool
    success: bool  # the coverage reached the success threshold (80 %)
    steps: int
    episode_return: float
    rooms_entered: int
    termination: str  # "collision", "success" or "timeout"
    coverage_at: dict[float, float] = field(default_factory=dict)  # time s -> coverage %
    auc: float = 0.0  # time-averaged coverage over [0, time limit], %
    shield_interventions: int | None = None  # steps the shield changed (None: not shielded)
    stalled_s: float = 0.0  # seconds at the end since the coverage last grew (stuck: ~ time_s)
    past_goal: bool = False  # flown on past the goal to a collision or the time limit
    # With past_goal: sim s when the coverage first reached 80 % (None: never).
    time_to_goal_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``return`` for the return, coverage-at keys as strings;
        ``time_to_goal_s`` only for an episode flown past the goal: one that ends there
        reaches it at its ``time_s``)."""
        d = asdict(self)
        if not d.pop("past_goal"):
            del d["time_to_goal_s"]
        d["return"] = d.pop("episode_return")
        d["start_pose"] = list(self.start_pose)
        d["coverage_at"] = {format_time(t): v for t, v in self.coverage_at.items()}
        return d


@dataclass(frozen=True)
class MeanStat:
    """Mean, sample std and 95 % normal-approximation interval of a quantity."""

    mean: float
    std: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class RateStat:
    """A rate (%) and its 95 % Wilson score interval (%)."""

    rate: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class GroupSummary:
    """The thesis's metrics and the coverage-vs-time statistics of a group of episodes."""

    n_episodes: int
    coverage: MeanStat
    time: MeanStat
    collision: RateStat
    success: RateStat
    timeout_rate: float
    coverage_at: dict[float, float]
    auc: MeanStat
    return_mean: float
    past_goal: bool = False  # episodes flown on past the goal
    time_to_goal: MeanStat | None = None  # with past_goal: over those that reached it (None: none)

    def to_dict(self) -> dict[str, Any]:
        """The ``results.json`` entry of this group (flat metric names), with the time to the
        goal for episodes flown past it (``None`` when none reached it)."""
        d: dict[str, Any] = {
            "n_episodes": self.n_episodes,
            "coverage_mean": self.coverage.mean,
            "coverage_std": self.coverage.std,
            "coverage_ci95": list(self.coverage.ci95),
            "time_mean": self.time.mean,
            "time_std": self.time.std,
            "time_ci95": list(self.time.ci95),
            "collision_rate": self.collision.rate,
            "collision_ci95": list(self.collision.ci95),
            "success_rate": self.success.rate,
            "success_ci95": list(self.success.ci95),
            "timeout_rate": self.timeout_rate,
            "coverage_at": {format_time(t): v for t, v in self.coverage_at.items()},
            "auc": self.auc.mean,
            "auc_std": self.auc.std,
            "auc_ci95": list(self.auc.ci95),
            "return_mean": self.return_mean,
        }
        if self.past_goal:
            goal = self.time_to_goal
            d["time_to_goal_mean"] = goal.mean if goal else None
            d["time_to_goal_std"] = goal.std if goal else None
            d["time_to_goal_ci95"] = list(goal.ci95) if goal else [None, None]
        return d


def format_time(t: float) -> str:
    """A time in seconds as a compact key: ``60`` for 60.0, ``12.5`` for 12.5."""
    return f"{t:g}"


def mean_stat(values: Sequence[float]) -> MeanStat:
    """Mean, sample std (ddof=1; 0 for one value) and ``mean +- 1.96 std / sqrt(n)``."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("mean_stat needs at least one value")
    mean = float(x.mean())
    std = float(x.std(ddof=1)) if x.size > 1 else 0.0
    half = Z95 * std / math.sqrt(x.size)
    return MeanStat(mean, std, (mean - half, mean + half))


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``, as fractions."""
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n > 0, got {successes} of {n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def spearman_rho(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation of paired values (ties get their average rank); NaN when
    either side is constant, as its ranks then carry no order."""
    if len(x) != len(y) or len(x) < 2:
        raise ValueError(
            f"need two equal-length sequences of >= 2 values, got {len(x)} and {len(y)}"
        )
    rx, ry = _average_ranks(x), _average_ranks(y)
    dx, dy = rx - rx.mean(), ry - ry.mean()
    scale = math.sqrt(float(dx @ dx) * float(dy @ dy))
    return float(dx @ dy) / scale if scale > 0 else math.nan


def _average_ranks(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    ranks = np.empty(v.size)
    ranks[np.argsort(v, kind="stable")] = np.arange(1, v.size + 1)
    for tied in np.unique(v):
        ranks[v == tied] = ranks[v == tied].mean()
    return ranks


def rate_stat(flags: Sequence[bool]) -> RateStat:
    """Percentage of true flags and its Wilson 95 % interval (%)."""
    n = len(flags)
    k = int(sum(bool(f) for f in flags))
    lo, hi = wilson_interval(k, n)
    return RateStat(100.0 * k / n, (100.0 * lo, 100.0 * hi))


def stalled_time(coverages: Sequence[float], dt: float) -> float:
    """Seconds between the last step that raised the coverage and the episode's end
    (``coverages`` as in :func:`coverage_curve_stats`): 0 for an episode that ended on a gain,
    such as a success; close to the whole episode for a drone that sits still."""
    c = np.asarray(coverages, dtype=np.float64)
    if c.size == 0:
        raise ValueError("the coverage curve is empty")
    gains = np.flatnonzero(np.diff(c) > 0.0)
    last = int(gains[-1]) + 1 if gains.size else 0
    return float((c.size - 1 - last) * dt)


def coverage_curve_stats(
    coverages: Sequence[float], dt: float, time_limit_s: float, times: Sequence[float]
) -> tuple[dict[float, float], float]:
    """Coverage at ``times`` and the normalised area under the coverage-vs-time curve.

    ``coverages[k]`` is the coverage after ``k`` steps of ``dt`` seconds (``coverages[0]``: after
    the reset's first scan). The coverage at time ``t`` is that after ``floor(t / dt)`` steps,
    or the final one if the episode ended earlier. The area integrates the piecewise-constant
    curve over ``[0, time_limit_s]`` and divides by ``time_limit_s`` (same unit as coverages).
    """
    c = np.asarray(coverages, dtype=np.float64)
    if c.size == 0:
        raise ValueError("the coverage curve is empty")
    if dt <= 0 or time_limit_s <= 0:
        raise ValueError("dt and time_limit_s must be > 0")
    at = {}
    for t in times:
        k = min(int(math.floor(t / dt + 1e-9)), c.size - 1)
        at[float(t)] = float(c[k])
    # Interval k = [k dt, (k+1) dt) holds the coverage after k steps (the final one once over).
    n = max(int(math.ceil(time_limit_s / dt - 1e-9)), 1)
    widths = np.full(n, dt)
    widths[-1] = time_limit_s - (n - 1) * dt
    auc = float(np.dot(c[np.minimum(np.arange(n), c.size - 1)], widths)) / time_limit_s
    return at, float(auc)


def report_times(times: Sequence[float], time_limit_s: float) -> tuple[float, ...]:
    """The coverage-at times reported for a time limit: those within it, plus the limit."""
    kept = sorted({float(t) for t in times if 0 < t <= time_limit_s} | {float(time_limit_s)})
    return tuple(kept)


def summarize(records: Sequence[EpisodeRecord]) -> GroupSummary:
    """Aggregate episodes (one policy on one scene, or pooled) into the thesis's metrics."""
    if not records:
        raise ValueError("no episode to summarize")
    times = sorted(set().union(*(r.coverage_at for r in records)))
    coverage_at = {t: float(np.mean([r.coverage_at[t] for r in records])) for t in times}
    to_goal = [r.time_to_goal_s for r in records if r.past_goal and r.time_to_goal_s is not None]
    return GroupSummary(
        n_episodes=len(records),
        coverage=mean_stat([r.coverage for r in records]),
        time=mean_stat([r.time_s for r in records]),
        collision=rate_stat([r.collided for r in records]),
        success=rate_stat([r.success for r in records]),
        timeout_rate=100.0 * sum(r.termination == "timeout" for r in records) / len(records),
        coverage_at=coverage_at,
        auc=mean_stat([r.auc for r in records]),
        return_mean=float(np.mean([r.episode_return for r in records])),
        past_goal=any(r.past_goal for r in records),
        time_to_goal=mean_stat(to_goal) if to_goal else None,
    )
