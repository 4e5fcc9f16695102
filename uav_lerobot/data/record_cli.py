"""``uav-record``: record expert or teleoperated episodes into a LeRobot dataset.

Examples::

    uav-record --expert=frontier --scene=train_1 --episodes=10 --repo-id=local/uav_expert
    uav-record --expert=gamepad --scene=train_2 --repo-id=local/uav_expert --resume=true
    uav-record --recipe=datasets/thesis_expert.yaml --repo-id=local/thesis_expert

Options may be spelled ``--repo-id`` or ``--repo_id`` (draccus). See ``docs/datasets.md``.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from uav_lerobot.cli_args import parse_config
from uav_lerobot.data.recorder import (
    DEFAULT_TASK,
    DatasetRecorder,
    EpisodeOutcome,
    RecorderError,
    record_episode,
)
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.experts.base import Pilot
from uav_lerobot.experts.dagger import DAggerPilot
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.ray_cluster import RayArgs, RayBackendError, check_backend, connected
from uav_lerobot.scenes.catalog import scene_list

logger = logging.getLogger(__name__)

SCRIPTED_EXPERTS = ("frontier", "window_frontier", "smooth", "reactive")
TELEOP_EXPERTS = ("gamepad", "keyboard")
#: ``--expert`` values; ``frontier_challenging`` is ``frontier`` with ``--mode=challenging``.
EXPERTS = (*SCRIPTED_EXPERTS, "frontier_challenging", *TELEOP_EXPERTS)
MODES = ("standard", "challenging")


@dataclass
class RecordConfig:
    """Record episodes flown by an expert or a human into a LeRobot dataset (v3.0, 4 fps).

    Every frame holds all observations (depth and semantic images, occupancy map, depth and
    semantic lines, velocities, frontier guide), the pose, the action, reward/done/success and
    the coverage; each episode's provenance (scene, spawn, expert, mode, seed...) goes into its
    task string and meta/uav_provenance.json. Each episode is committed as soon as it ends:
    Ctrl-C or kill -9 loses only the unfinished one. --resume=true appends (repairing a crash
    first); with --seed, episode i uses seed+i and a resumed run skips seeds already recorded,
    so the same command completes an interrupted run. Teleop pilots: SAVE keeps the episode,
    DISCARD drops it, QUIT drops it and stops. Dashes work too (--repo-id = --repo_id).
    With --learner-path, the checkpoint flies and the expert only labels (DAgger; --beta mixes in
    the expert's own actions). --shield.margin flies every action through the footprint shield
    (docs/shield.md); the recorded action is then the one flown, or DAgger's label.
    --backend=ray flies scripted experts' episodes as Ray tasks on a cluster while this process
    writes them, in order, as above (docs/scale_out.md).
    Examples: uav-record --expert=frontier --scene=train_1 --episodes=10 --repo-id=local/uav_expert
    ; uav-record --recipe=datasets/thesis_expert.yaml --repo-id=local/thesis_expert
    ; uav-record --scene=train_1 --episodes=12 --seed=6000 --time-limit-s=300
    --learner-path=outputs/train/uav_bc/checkpoints/last/pretrained_model --beta=0.3
    --repo-id=local/uav_dagger
    """

    # Pilot: frontier | frontier_challenging | window_frontier | smooth | reactive (scripted) |
    # gamepad | keyboard (human). window_frontier keeps no memory: its labels follow from the O4
    # inputs. smooth turns while it moves (labels smooth in the heading error, for BC).
    expert: str = "frontier"
    # Frontier expert mode: standard | challenging (frontier_challenging sets it).
    mode: str = "standard"
    # Scene: train_1..3, test_A..C, tiny, gen:<seed> or a floor-plan .yaml path; several,
    # comma-separated, record --episodes on each.
    scene: str = "train_1"
    # Episodes to record (>= 1; discarded teleop episodes do not count). With --seed these are
    # seeds seed..seed+N-1, and those the dataset already holds (--resume) count as done, so N is
    # the total of the run and its reruns; without --seed, N new episodes.
    episodes: int = 1
    # Dataset id; the dataset lives in --root.
    repo_id: str = "local/uav_expert"
    # Dataset directory (default: $HF_LEROBOT_HOME/<repo_id>, like LeRobot).
    root: str | None = None
    # Append to an existing dataset (created if missing); it must have the same features.
    resume: bool = False
    # Base seed: episode i resets the env (and seeds scripted pilots) with seed+i; none: random.
    seed: int | None = None
    # Flight controller: ideal (kinematic, the thesis's) | quadrotor (dynamic).
    controller: str = "ideal"
    # Spawn: train (random room, random yaw) or an evaluation start index of the scene.
    spawn: str = "train"
    # Episode time limit (s of sim time; 1500 s in the thesis).
    time_limit_s: float = TIME_LIMIT_S
    # Task text stored with every frame (the episode's provenance is appended to it).
    task: str = DEFAULT_TASK
    # Recipe YAML (datasets/<name>.yaml): records its entries instead of --scene/--expert/
    # --mode/--episodes/--seed/--spawn.
    recipe: str | None = None
    # Show a progress bar per episode.
    progress: bool = True
    # DAgger: a LeRobot checkpoint (uav_bc / uav_sac pretrained_model/) that flies while the
    # scripted --expert labels every state it visits; the recorded actions are the expert's.
    learner_path: str | None = None
    # DAgger: probability that a step flies the expert's action instead of the learner's.
    beta: float = 0.0
    # The footprint shield every flown action passes (a DAgger learner's too, so its episodes
    # reach the states it stalls in instead of ending at its first crash).
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    # With --backend=ray and no --ray.address, the CPUs of the Ray started on this machine
    # (the local backend records in this process).
    workers: int = 2
    # Where the episodes fly: local (in this process) or ray (one Ray task per episode on the
    # cluster of --ray.address, scripted experts only; needs `pip install 'uav-lerobot[ray]'`).
    # This process writes every episode either way, so the dataset is the same.
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)


@dataclass(frozen=True)
class RecipeEntry:
    """One line of a recipe: ``episodes`` episodes of ``expert`` on ``scene``."""

    scene: str
    expert: str
    episodes: int
    mode: str = "standard"
    seed: int | None = None
    controller: str = "ideal"
    spawn: str | int = "train"
    time_limit_s: float = TIME_LIMIT_S

    def __post_init__(self) -> None:
        from uav_lerobot.scenes.catalog import scene_info

        try:
            info = scene_info(self.scene)
        except (ValueError, OSError) as err:
            raise RecorderError(f"scene {self.scene!r}: {err}") from err
        expert, mode = _canonical_expert(self.expert, self.mode)
        object.__setattr__(self, "expert", expert)
        object.__setattr__(self, "mode", mode)
        spawn = parse_spawn(self.spawn)
        if isinstance(spawn, int) and not 0 <= spawn < info.n_evaluation_starts:
            raise RecorderError(
                f"spawn {spawn}: scene {self.scene!r} has evaluation starts "
                f"0..{info.n_evaluation_starts - 1}"
                if info.n_evaluation_starts
                else f"spawn {spawn}: scene {self.scene!r} has no evaluation starts"
            )
        object.__setattr__(self, "spawn", spawn)
        if self.episodes < 0:
            raise RecorderError(f"episodes must be >= 0, got {self.episodes}")
        if self.controller not in ("ideal", "quadrotor"):
            raise RecorderError(f"controller must be ideal or quadrotor, got {self.controller!r}")
        if self.time_limit_s <= 0:
            raise RecorderError(f"time_limit_s must be > 0, got {self.time_limit_s}")


@dataclass(frozen=True)
class Recipe:
    """A recipe file: a description and its entries."""

    description: str
    entries: tuple[RecipeEntry, ...] = field(default_factory=tuple)

    @property
    def total_episodes(self) -> int:
        """Episodes the recipe records."""
        return sum(e.episodes for e in self.entries)


def _canonical_expert(expert: str, mode: str) -> tuple[str, str]:
    if expert not in EXPERTS:
        raise RecorderError(f"unknown expert {expert!r}; choose one of {', '.join(EXPERTS)}")
    if mode not in MODES:
        raise RecorderError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
    if expert == "frontier_challenging":
        return "frontier", "challenging"
    if expert != "frontier" and mode != "standard":
        raise RecorderError(f"--mode={mode} applies to the frontier expert only")
    return expert, mode


def parse_spawn(spawn: str | int) -> str | int:
    """``"train"`` or an evaluation start index (``"3"`` -> 3)."""
    if isinstance(spawn, int) or (isinstance(spawn, str) and spawn.isdigit()):
        return int(spawn)
    if spawn != "train":
        raise RecorderError(f"spawn must be 'train' or a start index, got {spawn!r}")
    return spawn


def load_recipe(path: str | Path) -> Recipe:
    """Parse and validate a recipe YAML: ``description`` and a list of ``entries`` (each with
    scene, expert, episodes and optionally mode, seed, controller, spawn, time_limit_s)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise RecorderError(f"cannot read recipe {path}: {err}") from err
    if not isinstance(doc, dict) or not isinstance(doc.get("entries"), list):
        raise RecorderError(f"recipe {path} must be a mapping with a list of 'entries'")
    allowed = {f.name for f in fields(RecipeEntry)}
    entries = []
    for i, raw in enumerate(doc["entries"]):
        if not isinstance(raw, dict) or not {"scene", "expert", "episodes"} <= raw.keys():
            raise RecorderError(f"recipe {path} entry {i}: needs scene, expert and episodes")
        if unknown := set(raw) - allowed:
            raise RecorderError(f"recipe {path} entry {i}: unknown keys {sorted(unknown)}")
        entries.append(RecipeEntry(**raw))
    return Recipe(description=str(doc.get("description", "")), entries=tuple(entries))


def make_pilot(expert: str, mode: str = "standard", seed: int | None = None) -> Pilot:
    """A pilot for ``expert`` (``frontier``, ``frontier_challenging``, ``window_frontier``,
    ``smooth``, ``reactive``, ``gamepad``, ``keyboard``); experts are imported only when asked
    for."""
    expert, mode = _canonical_expert(expert, mode)
    try:
        if expert == "frontier":
            from uav_lerobot.experts.frontier import FrontierExpert

            return FrontierExpert(mode=mode, seed=seed)
        if expert == "window_frontier":
            from uav_lerobot.experts.window import WindowFrontierPilot

            return WindowFrontierPilot()
        if expert == "smooth":
            from uav_lerobot.experts.smooth import SmoothExpert

            return SmoothExpert(seed=seed)
        if expert == "reactive":
            from uav_lerobot.experts.reactive import ReactiveWanderer

            return ReactiveWanderer()
        from uav_lerobot.experts.teleop import make_teleop_pilot

        return make_teleop_pilot(expert)
    except ImportError as err:
        raise RecorderError(f"expert {expert!r} is not available: {err}") from err


def entries_from_config(cfg: RecordConfig) -> tuple[RecipeEntry, ...]:
    """The entries a run records: the recipe's, or one per ``--scene`` from ``--expert/...``."""
    if cfg.recipe:
        return load_recipe(cfg.recipe).entries
    if cfg.episodes < 1:
        raise RecorderError(f"--episodes must be >= 1, got {cfg.episodes}")
    try:
        scenes = scene_list(cfg.scene)
    except ValueError as err:  # a bad range
        raise RecorderError(str(err)) from err
    if not scenes:
        raise RecorderError("--scene is empty")
    return tuple(
        RecipeEntry(
            scene=scene,
            expert=cfg.expert,
            episodes=cfg.episodes,
            mode=cfg.mode,
            seed=cfg.seed,
            controller=cfg.controller,
            spawn=cfg.spawn,
            time_limit_s=cfg.time_limit_s,
        )
        for scene in scenes
    )


def _entry_key(rec: dict[str, Any]) -> tuple[Any, ...]:
    return (
        rec.get("scene"),
        rec.get("expert"),
        rec.get("mode"),
        rec.get("controller"),
        rec.get("learner"),
        rec.get("shield"),
    )


def _seeds(entry: RecipeEntry, recorded: set[int]) -> Iterator[int]:
    """Seeds for the entry's episodes: seed, seed+1... skipping ``recorded``; random without a
    seed."""
    if entry.seed is None:
        rng = np.random.default_rng()
        while True:
            yield int(rng.integers(2**31 - 1))
    seed = entry.seed
    while True:
        if seed not in recorded:
            yield seed
        seed += 1


def entry_provenance(
    entry: RecipeEntry, learner: Learner | None = None, shield: ShieldConfig | None = None
) -> dict[str, Any]:
    """The provenance every episode of ``entry`` starts from (the recorder adds the seed, the
    spawn pose and the outcome)."""
    prov: dict[str, Any] = {
        "scene": entry.scene,
        "expert": entry.expert,
        "mode": entry.mode,
        "controller": entry.controller,
        "augmentation": "none",
        "spawn_spec": entry.spawn,
        "time_limit_s": entry.time_limit_s,
    }
    if learner is not None:
        prov |= {"learner": learner.path, "beta": learner.beta}
    if shield is not None and shield.on:
        prov["shield"] = asdict(shield)
    return prov


def recorded_seeds(recorder: DatasetRecorder, prov: Mapping[str, Any]) -> set[int]:
    """Seeds ``recorder``'s dataset already holds for the scene, expert, mode, controller,
    learner and shield of ``prov``."""
    return {
        int(r["seed"])
        for r in recorder.provenance.values()
        if _entry_key(r) == _entry_key(prov) and r.get("seed") is not None
    }


def _done(entry: RecipeEntry, recorded: set[int]) -> int:
    """Episodes of a seeded ``entry`` already recorded (logged); 0 without a seed."""
    if entry.seed is None:
        return 0
    done = len(recorded & set(range(entry.seed, entry.seed + entry.episodes)))
    if done:
        logger.info("%s: %d of %d episodes already recorded", entry.scene, done, entry.episodes)
    return done


def episode_seeds(entry: RecipeEntry, recorded: set[int]) -> list[int]:
    """The seeds of the episodes ``entry`` still needs when every one of them is saved (a
    scripted expert's): seed, seed+1... skipping ``recorded``, random without a seed."""
    return list(itertools.islice(_seeds(entry, recorded), entry.episodes - _done(entry, recorded)))


@dataclass(frozen=True)
class Learner:
    """DAgger: the checkpoint that flies while the expert labels, and the expert's share."""

    path: str
    beta: float = 0.0

    def __post_init__(self) -> None:
        from uav_lerobot.evaluation.checkpoint import read_checkpoint_config, verify_weights

        if not 0.0 <= self.beta <= 1.0:
            raise RecorderError(f"beta must be in [0, 1], got {self.beta}")
        try:  # before a dataset is created for it
            read_checkpoint_config(self.path)
            verify_weights(self.path)
        except (OSError, ValueError) as err:
            raise RecorderError(f"learner {self.path}: {err}") from err

    def load(self) -> Pilot:
        """The checkpoint as a pilot (``RecorderError`` when it cannot be loaded)."""
        from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot

        try:
            return load_checkpoint_pilot(self.path)
        except (OSError, ValueError) as err:
            raise RecorderError(f"learner {self.path}: {err}") from err


def entry_env(entry: RecipeEntry, shield: ShieldConfig | None = None) -> gym.Env:
    """The env ``entry``'s episodes fly in: every observation, inside the shield when given."""
    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.experts.shield_wrapper import shielded

    base = ExploreEnv(
        scene=entry.scene,
        observations="all",
        controller=entry.controller,
        spawn=entry.spawn,
        time_limit_s=entry.time_limit_s,
    )
    return base if shield is None else shielded(base, shield)


def record_entries(
    entries: Sequence[RecipeEntry],
    recorder: DatasetRecorder,
    task: str = DEFAULT_TASK,
    progress: bool = True,
    learner: Learner | None = None,
    shield: ShieldConfig | None = None,
) -> list[EpisodeOutcome]:
    """Record every entry into ``recorder``'s dataset; stops early when a pilot quits.

    Seeded entries skip seeds the dataset already holds for the same scene, expert, mode and
    controller (and learner), and count them towards ``episodes``, so a rerun completes an
    interrupted one. With ``learner``, its checkpoint flies and each entry's (scripted) expert
    labels the states (DAgger). With ``shield`` on, every flown action passes it (recorded in
    each episode's provenance).
    """
    if learner is not None and any(e.expert in TELEOP_EXPERTS for e in entries):
        raise RecorderError("DAgger (--learner-path) needs a scripted expert to label states")
    learner_pilot = learner.load() if learner is not None else None
    outcomes: list[EpisodeOutcome] = []
    for entry in entries:
        prov = entry_provenance(entry, learner, shield)
        recorded = recorded_seeds(recorder, prov)
        done = _done(entry, recorded)
        if done >= entry.episodes:
            continue
        env = entry_env(entry, shield)
        teleop = entry.expert in TELEOP_EXPERTS
        pilot = make_pilot(entry.expert, entry.mode) if teleop else None
        seeds = _seeds(entry, recorded)
        try:
            while done < entry.episodes:
                seed = next(seeds)
                episode_pilot = pilot or make_pilot(entry.expert, entry.mode, seed)
                if learner_pilot is not None:
                    episode_pilot = DAggerPilot(episode_pilot, learner_pilot, learner.beta, seed)
                if not episode_pilot.wait_for_start():
                    return outcomes
                try:
                    outcome = record_episode(
                        env, episode_pilot, recorder, seed, prov, task, progress
                    )
                finally:
                    if pilot is None:
                        episode_pilot.close()
                outcomes.append(outcome)
                logger.info(
                    "episode %s: %s after %d steps, coverage %.1f%%",
                    outcome.episode_index if outcome.saved else "-",
                    outcome.end,
                    outcome.steps,
                    100 * outcome.coverage,
                )
                if outcome.end == "quit":
                    return outcomes
                done += outcome.saved
        finally:
            if pilot is not None:
                pilot.close()
            env.close()
    return outcomes


def _check_backend(cfg: RecordConfig, entries: Sequence[RecipeEntry]) -> None:
    """``--backend`` and ``--ray.*``, and what the Ray backend cannot fly (``RecorderError``)."""
    try:
        check_backend(cfg.backend, cfg.ray)
    except ValueError as err:
        raise RecorderError(str(err)) from None
    if cfg.backend != "ray":
        return
    if cfg.workers < 1:
        raise RecorderError(f"--workers must be >= 1, got {cfg.workers}")
    if teleop := sorted({e.expert for e in entries} & set(TELEOP_EXPERTS)):
        raise RecorderError(
            f"--backend=ray flies scripted experts only: a {teleop[0]} pilot flies on this "
            "machine (--backend=local)"
        )
    if cfg.learner_path:
        raise RecorderError("--backend=ray does not fly a --learner-path yet: use --backend=local")


def run(cfg: RecordConfig) -> list[EpisodeOutcome]:
    """Record what ``cfg`` asks for (see :class:`RecordConfig`)."""
    entries = entries_from_config(cfg)
    if cfg.beta and not cfg.learner_path:
        raise RecorderError("--beta applies to DAgger only: give --learner-path too")
    if cfg.learner_path and any(e.expert in TELEOP_EXPERTS for e in entries):
        raise RecorderError("DAgger (--learner-path) needs a scripted expert to label states")
    _check_backend(cfg, entries)
    learner = Learner(cfg.learner_path, cfg.beta) if cfg.learner_path else None
    on_ray = cfg.backend == "ray"
    with (
        connected(cfg.ray, cfg.workers) if on_ray else contextlib.nullcontext(),
        DatasetRecorder(cfg.repo_id, cfg.root, resume=cfg.resume) as recorder,
    ):
        if on_ray:
            from uav_lerobot.data.ray_record import record_entries_on_ray

            outcomes = record_entries_on_ray(entries, recorder, cfg.task, cfg.progress, cfg.shield)
        else:
            outcomes = record_entries(
                entries, recorder, cfg.task, cfg.progress, learner, cfg.shield
            )
        logger.info(
            "%s: %d episodes saved in this run, %d in the dataset at %s",
            cfg.repo_id,
            sum(o.saved for o in outcomes),
            recorder.num_episodes,
            recorder.root,
        )
    return outcomes


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uav-record``; returns the exit status (130 after Ctrl-C)."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)  # codec probing chatter
    try:
        cfg = parse_config(RecordConfig, sys.argv[1:] if argv is None else argv, prog="uav-record")
    except SystemExit as done:  # a bad flag (reported) or --help
        return int(done.code or 0)
    try:
        run(cfg)
    except (RecorderError, RayBackendError) as err:
        print(f"uav-record: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("uav-record: interrupted; every finished episode is saved", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
