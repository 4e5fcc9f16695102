"""Running evaluation episodes: one job per (policy, scene, start), in-process, on a pool or on
any other :data:`Executor` (``uav_lerobot.evaluation.ray_backend``: a Ray cluster).

Every episode is seeded from (base seed, scene, start index) only, and each job builds its
pilot afresh (checkpoints are loaded once per worker and reset), so results do not depend on
the worker count or on which worker ran which job. Workers ignore SIGINT; the parent catches
Ctrl-C, terminates the pool and returns what finished.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from tqdm import tqdm

from uav_lerobot.data.features import frame_from_step
from uav_lerobot.data.provenance import provenance_task
from uav_lerobot.data.recorder import DEFAULT_TASK
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.envs.rewards import RewardWeights
from uav_lerobot.evaluation.metrics import EpisodeRecord, coverage_curve_stats, stalled_time
from uav_lerobot.evaluation.policies import PilotFactory, PolicySpec, make_pilot_factory
from uav_lerobot.evaluation.visitation import PackedMask, observed_mask, swept_mask
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import ShieldWrapper
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.spec import DEFAULT_DRONE, DroneSpec


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run: the policy's index in the run's policy list, scene and start."""

    policy_index: int
    scene: str
    start_index: int


@dataclass(frozen=True)
class RunSettings:
    """Everything a worker needs to run jobs (picklable)."""

    policies: tuple[PolicySpec, ...]
    # (scene name, what to load it from: a catalog name or a floor-plan path); a scene missing
    # here loads from its name.
    scene_files: tuple[tuple[str, str], ...] = ()
    controller: str = "ideal"
    hull: str = "box"  # the drone's collision hull (DroneSpec.hull)
    time_limit_s: float = TIME_LIMIT_S
    coverage_times: tuple[float, ...] = (TIME_LIMIT_S,)
    seed: int = 0
    device: str = "cpu"
    record: bool = False  # keep every frame (envs then give all observation keys)
    continue_past_goal: bool = False  # episodes go on past 80 % coverage (RewardWeights)

    def scene_file(self, scene: str) -> str:
        """What scene ``scene`` (a name) loads from."""
        return dict(self.scene_files).get(scene, scene)


@dataclass(frozen=True)
class Recording:
    """An episode's dataset frames (``frame_from_step`` dicts) and its provenance."""

    frames: list[dict[str, Any]]
    provenance: dict[str, Any]


@dataclass(frozen=True)
class EpisodeOutput:
    """A finished episode: its record, its swept / observed cells on the world grid, and its
    frames when recording."""

    job: EpisodeJob
    record: EpisodeRecord
    grid_spec: GridSpec
    visited: PackedMask
    observed: PackedMask
    recording: Recording | None = None


def episode_seed(base_seed: int, scene: str, start_index: int) -> int:
    """The seed of the episode on the scene named ``scene`` (a floor-plan file's ``name:``,
    wherever the file lies) from start ``start_index`` (any policy)."""
    return zlib.crc32(f"{base_seed}:{scene}:{start_index}".encode()) & 0x7FFFFFFF


def _termination(info: dict, truncated: bool) -> str:
    if info["collided"]:
        return "collision"
    return "timeout" if truncated else "success"


def run_episode(
    env: ExploreEnv,
    pilot_factory: PilotFactory,
    policy: str,
    scene: str,
    start_index: int,
    seed: int,
    coverage_times: Sequence[float],
    provenance: dict[str, Any] | None = None,
    shield: ShieldConfig | None = None,
    scene_file: str | None = None,
) -> tuple[EpisodeRecord, list[tuple[float, float]], Recording | None]:
    """Fly one episode from evaluation start ``start_index`` of ``scene`` to its end, through
    the footprint ``shield`` when one is given (a fresh
    :class:`~uav_lerobot.experts.shield_wrapper.ShieldWrapper` around ``env``, no penalty).

    Returns the episode's record, its trajectory (drone positions, one per step) and, when
    ``provenance`` is given (the env must give every observation key), its dataset frames
    (the flown actions) with the provenance completed by scene (what it loads from), seed and
    spawn pose. ``scene`` is the scene's name in the record; ``scene_file`` what the env loads
    it from, when that differs (a floor-plan path).
    """
    flown = env if shield is None else ShieldWrapper(env, shield)
    options = {"scene": scene_file or scene, "spawn": start_index}
    obs, info = flown.reset(seed=seed, options=options)
    start_pose = tuple(float(v) for v in env.runtime.evaluation_start(start_index))
    recording = None
    if provenance is not None:
        spawn = [round(float(v), 4) for v in info["pose"]]
        prov = {**provenance, "scene": options["scene"], "seed": seed, "spawn": spawn}
        recording = Recording([], prov)
        task = provenance_task(DEFAULT_TASK, prov)
    pilot = pilot_factory(seed)
    pilot.reset(env)
    coverages = [info["coverage"]]
    time_to_goal_s = 0.0 if info["is_success"] else None
    total_return = 0.0
    interventions = 0
    done = truncated = False
    while not done:
        action = pilot.act(env, obs)
        next_obs, reward, terminated, truncated, next_info = flown.step(action)
        done = terminated or truncated
        interventions += int(next_info.get("shield_intervened", False))
        if recording is not None:
            recording.frames.append(
                frame_from_step(
                    obs,
                    next_info.get("executed_action", action),
                    reward,
                    done=done,
                    success=bool(next_info["is_success"]),
                    info=info,
                    truncated=truncated and not terminated,
                    task=task,
                )
            )
        total_return += reward
        coverages.append(next_info["coverage"])
        if time_to_goal_s is None and next_info["is_success"]:
            time_to_goal_s = float(next_info["time_s"])
        obs, info = next_obs, next_info
    pilot.close()
    past_goal = env.reward_weights.continue_past_goal
    at, auc = coverage_curve_stats(
        [100.0 * c for c in coverages], env.clock.policy_dt, env.time_limit_s, coverage_times
    )
    record = EpisodeRecord(
        policy=policy,
        scene=scene,
        start_index=start_index,
        start_pose=start_pose,
        seed=seed,
        coverage=100.0 * info["coverage"],
        time_s=float(info["time_s"]),
        collided=bool(info["collided"]),
        success=bool(info["is_success"]),
        steps=len(coverages) - 1,
        episode_return=float(total_return),
        rooms_entered=int(info["rooms_entered"]),
        termination=_termination(info, truncated),
        coverage_at=at,
        auc=auc,
        shield_interventions=None if shield is None else interventions,
        stalled_s=stalled_time(coverages, env.clock.policy_dt),
        past_goal=past_goal,
        time_to_goal_s=time_to_goal_s if past_goal else None,
    )
    return record, list(env.trajectory), recording


@dataclass
class EpisodeWorker:
    """Runs jobs with envs cached per (scene, observation keys) and pilot factories per policy."""

    settings: RunSettings
    _envs: dict[tuple[str, tuple[str, ...]], ExploreEnv] = field(default_factory=dict)
    _factories: dict[int, PilotFactory] = field(default_factory=dict)

    def _env(self, scene: str, keys: tuple[str, ...]) -> ExploreEnv:
        observations = "all" if self.settings.record else keys
        env = self._envs.get((scene, keys))
        if env is None:
            env = ExploreEnv(
                scene=self.settings.scene_file(scene),
                observations=observations,
                controller=self.settings.controller,
                drone=DroneSpec(hull=self.settings.hull),
                reward_weights=RewardWeights(continue_past_goal=self.settings.continue_past_goal),
                time_limit_s=self.settings.time_limit_s,
            )
            self._envs[(scene, keys)] = env
        return env

    def _factory(self, index: int) -> PilotFactory:
        if index not in self._factories:
            s = self.settings
            self._factories[index] = make_pilot_factory(s.policies[index], s.device)
        return self._factories[index]

    def run(self, job: EpisodeJob) -> EpisodeOutput:
        """Run one job and summarise it."""
        spec = self.settings.policies[job.policy_index]
        env = self._env(job.scene, spec.observations)
        s = self.settings
        seed = episode_seed(s.seed, job.scene, job.start_index)
        provenance = None
        if s.record:
            provenance = {
                "expert": spec.name,
                "mode": spec.mode,
                "controller": s.controller,
                "hull": s.hull,
                "source": "uav-eval",
                "start_index": job.start_index,
            }
        record, trajectory, recording = run_episode(
            env,
            self._factory(job.policy_index),
            spec.name,
            job.scene,
            job.start_index,
            seed,
            s.coverage_times,
            provenance,
            spec.shield,
            s.scene_file(job.scene),
        )
        grid = env.runtime.grid
        visited = swept_mask(grid.spec, trajectory, DEFAULT_DRONE.half_size[0])
        return EpisodeOutput(
            job=job,
            record=record,
            grid_spec=grid.spec,
            visited=PackedMask.pack(visited),
            observed=PackedMask.pack(observed_mask(grid.states)),
            recording=recording,
        )

    def close(self) -> None:
        """Close the cached envs."""
        for env in self._envs.values():
            env.close()
        self._envs.clear()


_WORKER: EpisodeWorker | None = None


def one_torch_thread(settings: RunSettings) -> int | None:
    """Keep torch to one thread when a checkpoint runs (the policy is a small MLP queried
    once per step: a second thread only syncs and competes with whatever runs beside it; on
    1 worker, 1.2x faster alone and 2x beside a busy torch process, docs/evaluation.md). The
    thread count it replaced, or None if no checkpoint runs."""
    if not any(p.kind == "checkpoint" for p in settings.policies):
        return None
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    return threads


def _init_worker(settings: RunSettings) -> None:
    """Pool initializer: ignore Ctrl-C (the parent handles it), keep torch to one thread per
    worker when a checkpoint runs, and build this worker's state."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_torch_thread(settings)
    _WORKER = EpisodeWorker(settings)


def _run_in_worker(job: EpisodeJob) -> EpisodeOutput:
    assert _WORKER is not None, "worker not initialised"
    return _WORKER.run(job)


#: Runs ``jobs`` with ``settings`` and yields their outputs as they finish (in job order when
#: the third argument, ``ordered``, is true); closing the iterator stops what still runs.
Executor = Callable[[RunSettings, Sequence[EpisodeJob], bool], Iterator[EpisodeOutput]]


def _outputs(
    settings: RunSettings, jobs: Sequence[EpisodeJob], workers: int, ordered: bool
) -> Iterator[EpisodeOutput]:
    if workers == 1:
        worker = EpisodeWorker(settings)
        threads = one_torch_thread(settings)
        try:
            yield from map(worker.run, jobs)
        finally:
            worker.close()
            if threads is not None:
                import torch

                torch.set_num_threads(threads)
        return
    pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=(settings,))
    try:
        imap = pool.imap if ordered else pool.imap_unordered
        yield from imap(_run_in_worker, jobs, chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def local_executor(workers: int = 2) -> Executor:
    """An executor running jobs on ``workers`` processes of this machine (1: in this process;
    never more processes than jobs)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")

    def execute(
        settings: RunSettings, jobs: Sequence[EpisodeJob], ordered: bool
    ) -> Iterator[EpisodeOutput]:
        return _outputs(settings, jobs, max(1, min(workers, len(jobs))), ordered)

    return execute


def run_jobs(
    settings: RunSettings,
    jobs: Sequence[EpisodeJob],
    executor: Executor | None = None,
    progress: bool = True,
    on_output: Callable[[EpisodeOutput], None] | None = None,
    ordered: bool = False,
) -> tuple[list[EpisodeOutput], bool]:
    """Run ``jobs`` on ``executor`` (default: :func:`local_executor`'s 2 processes) with a
    progress bar.

    Returns the finished episodes in job order, without their recordings, and whether all of
    them finished (False after Ctrl-C, which stops the workers and keeps what was done).
    ``on_output`` sees each episode, recording included, as it finishes, or in job order if
    ``ordered``.
    """
    order = {job: i for i, job in enumerate(jobs)}
    done: list[EpisodeOutput] = []
    bar = tqdm(
        total=len(jobs), desc="episodes", unit="ep", disable=not progress, dynamic_ncols=True
    )
    complete = True
    outputs = (executor or local_executor())(settings, jobs, ordered)
    try:
        for out in outputs:
            if on_output is not None:
                on_output(out)
            done.append(replace(out, recording=None))
            bar.set_postfix_str(
                f"{out.record.policy} {out.record.scene} {out.record.coverage:.0f}%"
            )
            bar.update()
    except KeyboardInterrupt:
        complete = False
    finally:
        outputs.close()
        bar.close()
    done.sort(key=lambda o: order[o.job])
    return done, complete
