"""Fly a pilot on ``ExploreEnv(observations="all")`` and buffer the flight as an :class:`Episode`.

Pilots by name: ``frontier`` (:class:`~uav_lerobot.experts.frontier.FrontierExpert`), ``reactive``
(:class:`~uav_lerobot.experts.reactive.ReactiveWanderer`), ``random`` (the evaluation's
``RandomPilot``), or a checkpoint directory (``uav_lerobot.evaluation.policies``'s
``load_checkpoint_pilot``). The frontier expert and the evaluation module are imported lazily.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from uav_lerobot.envs.explore_env import ExploreEnv, SpawnSpec
from uav_lerobot.experts.base import Pilot
from uav_lerobot.experts.reactive import ReactiveWanderer
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import shielded
from uav_lerobot.viz.episode import GRID_EVERY, Episode, Event, room_events, snapshot_due

PILOT_NAMES = ("frontier", "window_frontier", "reactive", "random")
_POLICIES = "uav_lerobot.evaluation.policies"
_FRONTIER = "uav_lerobot.experts.frontier"
_WINDOW = "uav_lerobot.experts.window"
_IMAGES = ("depth", "semantic", "occupancy")  # the observations an Episode keeps


def _lazy(module: str, what: str) -> ModuleType:
    """Import ``module`` (written elsewhere in the project) or say what is missing."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module:
            raise
        raise RuntimeError(f"{what} needs {module}, which this checkout does not have") from err


def make_pilot(name: str | None, path: Path | None = None, seed: int | None = None) -> Pilot:
    """The pilot called ``name`` (:data:`PILOT_NAMES`), or the checkpoint policy at ``path``."""
    if path is not None:
        if name:
            raise ValueError("give either a pilot name or a checkpoint path, not both")
        return _lazy(_POLICIES, "checkpoint policies").load_checkpoint_pilot(Path(path))
    if name == "reactive":
        return ReactiveWanderer()
    if name == "random":
        return _lazy(_POLICIES, "the random pilot").RandomPilot(seed)
    if name == "frontier":
        return _lazy(_FRONTIER, "the frontier expert").FrontierExpert(mode="standard", seed=seed)
    if name == "window_frontier":
        return _lazy(_WINDOW, "the window-frontier pilot").WindowFrontierPilot()
    raise ValueError(f"unknown pilot {name!r}: use one of {', '.join(PILOT_NAMES)} or a path")


def _outcome_events(step: int, info: dict[str, Any], was: dict[str, Any]) -> list[Event]:
    events = []
    if info["collided"] and not was["collided"]:
        x, y = (float(v) for v in info["pose"][:2])
        events.append(Event(step, "ERROR", f"collision at ({x:.2f}, {y:.2f})"))
    if info["is_success"] and not was["is_success"]:
        events.append(Event(step, "INFO", f"success: coverage {info['coverage']:.1%}"))
    return events


def rollout_episode(
    pilot: Pilot,
    scene: str,
    start: SpawnSpec = "train",
    seconds: float = 120.0,
    seed: int = 0,
    grid_every: int = GRID_EVERY,
    controller: str = "ideal",
    shield: ShieldConfig | None = None,
) -> Episode:
    """Fly ``pilot`` on ``scene`` from ``start`` for up to ``seconds`` of sim time (or until the
    episode terminates), through the footprint ``shield`` when it is on, and return the whole
    flight (the flown actions), world grid every ``grid_every`` steps."""
    base = ExploreEnv(
        scene=scene,
        observations="all",
        controller=controller,
        spawn=start,
        time_limit_s=seconds,
        seed=seed,
    )
    env = base if shield is None else shielded(base, shield)
    obs, info = env.reset(seed=seed)
    pilot.reset(base)
    rt = base.runtime
    images: dict[str, list[np.ndarray]] = {key: [obs[key]] for key in _IMAGES}
    infos: list[dict[str, Any]] = [info]
    actions: list[np.ndarray] = []
    rewards: list[float] = []
    grid_steps, grids = [0], [rt.grid.states.copy()]
    events: list[Event] = []
    done = False
    try:
        while not done:
            action = np.asarray(pilot.act(base, obs), dtype=np.float32)
            obs, reward, terminated, truncated, new_info = env.step(action)
            step = len(infos)
            actions.append(np.asarray(new_info.get("executed_action", action), np.float32))
            rewards.append(float(reward))
            for key in _IMAGES:
                images[key].append(obs[key])
            events += _outcome_events(step, new_info, infos[-1])
            infos.append(new_info)
            done = terminated or truncated
            if truncated:
                events.append(Event(step, "INFO", f"time limit: {new_info['time_s']:.0f} s"))
            if snapshot_due(step, grid_every) or done:
                grid_steps.append(step)
                grids.append(rt.grid.states.copy())
    finally:
        pilot.close()
        env.close()
    pose = np.stack([i["pose"] for i in infos])
    where = "" if start == "train" else f"start {start}, "
    title = f"{getattr(pilot, 'kind', type(pilot).__name__)} on {scene} ({where}seed {seed})"
    return Episode(
        title=title,
        plan=rt.plan,
        grid_spec=rt.grid.spec,
        dt=base.clock.policy_dt,
        pose=pose,
        depth=np.stack(images["depth"]),
        semantic=np.stack(images["semantic"]),
        occupancy=np.stack(images["occupancy"]),
        coverage=np.array([i["coverage"] for i in infos]),
        actions=np.array(actions, dtype=np.float32).reshape(-1, 2),
        rewards=np.array(rewards),
        grid_steps=np.array(grid_steps),
        grids=np.stack(grids),
        events=sorted(
            [Event(0, "INFO", title), *room_events(rt.plan, pose), *events], key=lambda e: e.step
        ),
    )
