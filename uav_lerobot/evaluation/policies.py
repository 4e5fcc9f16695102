"""What ``uav-eval`` can evaluate: built-in baselines and LeRobot checkpoints.

A :class:`PolicySpec` is a picklable description (sent to worker processes); a worker turns it
into a pilot factory with :func:`make_pilot_factory`, which builds one pilot per episode, seeded
from the episode.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.envs.observations import resolve_observation_keys
from uav_lerobot.evaluation.checkpoint import (
    checkpoint_summary,
    default_label,
    load_checkpoint_pilot,
    verify_weights,
)
from uav_lerobot.experts.base import ScriptedPilot
from uav_lerobot.experts.shield import GUARD_MARGIN, ShieldConfig

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.experts.base import Pilot

#: Built-in baselines accepted by ``--policy``.
BUILTIN_POLICIES: tuple[str, ...] = ("frontier", "window_frontier", "smooth", "random")
#: A ``--label`` ``<name>@<tag>`` (e.g. ``bc_sac@seed1``) names one training seed of ``<name>``:
#: the tables add a ``<name>`` row pooled over the episodes of all its seeds (suffixes such as
#: ``+sampled`` or a shield's stay on the pooled name).
_SEED_LABEL = re.compile(r"^(?P<name>[^@]+)@(?P<tag>[^@+#]+)(?P<suffix>.*)$")


def seed_pools(labels: Sequence[str]) -> dict[str, list[str]]:
    """``{pooled name: [its labels]}`` for the labels ``<name>@<tag><suffix>``, in the labels'
    order; the pooled name is ``<name><suffix>``."""
    pools: dict[str, list[str]] = {}
    for label in labels:
        match = _SEED_LABEL.match(label)
        if match:
            pools.setdefault(match["name"] + match["suffix"], []).append(label)
    return pools


#: Observation set of the baselines unless ``--observations`` says otherwise.
DEFAULT_OBSERVATIONS = "O4"

PilotFactory = Callable[[int], "Pilot"]


@dataclass(frozen=True)
class PolicySpec:
    """One evaluated policy: its label in the outputs, kind and env observation keys."""

    name: str
    kind: str  # "frontier", "window_frontier", "smooth", "random", "checkpoint" or "onnx"
    observations: tuple[str, ...]
    mode: str | None = None  # frontier expert mode
    path: str | None = None  # checkpoint directory or ONNX file
    policy_type: str | None = None  # checkpoint config.json "type"
    shield: ShieldConfig | None = None  # flown through this footprint shield (shield_wrapper)
    sample_actions: bool = False  # a checkpoint's actions drawn from its distribution


class RandomPilot(ScriptedPilot):
    """Uniformly random actions over the action box (forward [0, 1], yaw rate [-1, 1]), seeded."""

    kind = "random"

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """A fresh uniform action; ignores the observation."""
        return self._rng.uniform((0.0, -1.0), (1.0, 1.0)).astype(np.float32)


class OnnxPilot(ScriptedPilot):
    """An ``uav-export`` ONNX file flown with onnxruntime (one thread, deterministic)."""

    kind = "onnx"

    def __init__(self, path: str | Path) -> None:
        from uav_lerobot.export.onnx_actor import OnnxActor

        self.actor = OnnxActor(path)

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The file's action for the env observation ``obs``."""
        return self.actor.act(obs).astype(np.float32)


def shield_label(shield: ShieldConfig) -> str:
    """The label suffix of a policy flown through ``shield``: ``+shield`` at the
    window-frontier pilot's own margin (:data:`~uav_lerobot.experts.shield.GUARD_MARGIN`),
    else ``+shield_m<margin>``, then ``_turn<steps>`` when
    ``turn_steps`` is set, ``_held<turn>`` when ``held_turn`` is and ``_room<m>`` when
    ``turn_room`` is."""
    default = shield.margin == GUARD_MARGIN
    suffix = "+shield" if default else f"+shield_m{shield.margin:g}"
    if shield.turn_steps:
        suffix += f"_turn{shield.turn_steps}"
    if shield.held_turn:
        suffix += f"_held{shield.held_turn:g}"
    if shield.turn_room is not None:
        suffix += f"_room{shield.turn_room:g}"
    return suffix


def resolve_policies(
    names: Sequence[str],
    paths: Sequence[str],
    observations: str | None = None,
    frontier_mode: str = "standard",
    shield: ShieldConfig | None = None,
    sample_actions: bool = False,
    labels: Sequence[str] = (),
    onnx_files: Sequence[str] = (),
) -> list[PolicySpec]:
    """Specs for built-in baselines ``names`` then checkpoints ``paths``, with unique labels.

    Baselines fly with ``observations`` (default O4; the frontier expert ignores them);
    checkpoints with the set recorded in their config. The frontier expert runs in
    ``frontier_mode`` (labelled ``frontier_<mode>`` unless ``standard``). With ``shield`` every
    policy flies through that footprint shield, its label ending in :func:`shield_label`. With
    ``sample_actions`` checkpoints draw their actions from their distribution, labelled
    ``+sampled`` (the baselines are unchanged). Labels ``<name>@<tag>`` are seeds of ``<name>``
    (:func:`seed_pools`), a name no other policy may have. Checkpoint ``i`` is labelled
    ``labels[i]``, else by :func:`~uav_lerobot.evaluation.checkpoint.default_label` (``bc``,
    ``sac``, ``bc_sac``); a repeated label gets ``#2``, ``#3``... Raises ``ValueError`` for unknown
    baselines or modes, unreadable checkpoints or unsupported policy types, more labels than
    checkpoints, and when nothing is given. ``onnx_files`` (``uav-export`` files) fly with
    onnxruntime, labelled ``<file stem>.onnx``, on the observation set they were exported for.
    """
    if not names and not paths and not onnx_files:
        raise ValueError("no policy given: use --policy=frontier,random and/or --policy.path=DIR")
    if len(labels) > len(paths):
        raise ValueError(
            f"--label gives {len(labels)} names for {len(paths)} --policy.path checkpoint(s): "
            "one per checkpoint, in order"
        )
    unknown = [n for n in names if n not in BUILTIN_POLICIES]
    if unknown:
        raise ValueError(
            f"unknown policy {', '.join(map(repr, unknown))}: built-in baselines are "
            f"{', '.join(BUILTIN_POLICIES)}; use --policy.path=DIR for a LeRobot checkpoint"
        )
    if "frontier" in names:
        from uav_lerobot.experts.frontier import MODES

        if frontier_mode not in MODES:
            raise ValueError(
                f"unknown frontier mode {frontier_mode!r}: use one of {', '.join(MODES)}"
            )
    keys = resolve_observation_keys(observations or DEFAULT_OBSERVATIONS)
    specs = []
    for name in dict.fromkeys(names):
        if name == "frontier":
            label = name if frontier_mode == "standard" else f"{name}_{frontier_mode}"
            specs.append(PolicySpec(label, name, keys, mode=frontier_mode))
        else:
            specs.append(PolicySpec(name, name, keys))
    for i, raw in enumerate(paths):
        path = Path(raw)
        policy_type, ckpt_keys = checkpoint_summary(path)
        verify_weights(path)  # a truncated file fails the plan, not a worker mid-run
        label = labels[i] if i < len(labels) else default_label(path)
        specs.append(
            PolicySpec(
                name=f"{label}+sampled" if sample_actions else label,
                kind="checkpoint",
                observations=ckpt_keys,
                path=str(path),
                policy_type=policy_type,
                sample_actions=sample_actions,
            )
        )
    for raw in onnx_files:
        from uav_lerobot.export.onnx_actor import OnnxActor

        actor = OnnxActor(raw)  # an unreadable file fails the plan, not a worker mid-run
        specs.append(
            PolicySpec(
                name=f"{Path(raw).stem}.onnx",
                kind="onnx",
                observations=resolve_observation_keys(actor.observations),
                path=str(raw),
                policy_type=actor.metadata["policy_type"],
            )
        )
    if shield is not None:
        suffix = shield_label(shield)
        specs = [replace(spec, name=f"{spec.name}{suffix}", shield=shield) for spec in specs]
    seen: dict[str, int] = {}
    unique = []
    for spec in specs:
        seen[spec.name] = seen.get(spec.name, 0) + 1
        if seen[spec.name] > 1:
            spec = PolicySpec(**{**spec.__dict__, "name": f"{spec.name}#{seen[spec.name]}"})
        unique.append(spec)
    names = [spec.name for spec in unique]
    for pooled, members in seed_pools(names).items():
        if pooled in names:
            raise ValueError(
                f"--label {pooled!r} is also the pooled name of the seeds {', '.join(members)}: "
                "rename one of them"
            )
    return unique


def make_pilot_factory(spec: PolicySpec, device: str = "cpu") -> PilotFactory:
    """A function ``seed -> Pilot`` giving a fresh (or freshly reset) pilot per episode (the
    runner flies ``spec.shield`` around the env, not the pilot).

    Checkpoints are loaded once; each call re-seeds torch so sampling policies are
    reproducible per episode.
    """
    if spec.kind == "random":
        return RandomPilot
    if spec.kind == "frontier":
        from uav_lerobot.experts.frontier import FrontierExpert

        mode = spec.mode or "standard"
        return lambda seed: FrontierExpert(mode=mode, seed=seed)
    if spec.kind == "window_frontier":
        from uav_lerobot.experts.window import WindowFrontierPilot

        return lambda seed: WindowFrontierPilot()
    if spec.kind == "smooth":
        from uav_lerobot.experts.smooth import SmoothExpert

        return lambda seed: SmoothExpert(seed=seed)
    if spec.kind == "checkpoint":
        import torch

        pilot = load_checkpoint_pilot(spec.path, device=device, sample_actions=spec.sample_actions)

        def reseeded(seed: int) -> Pilot:
            torch.manual_seed(seed)
            return pilot

        return reseeded
    if spec.kind == "onnx":
        pilot = OnnxPilot(spec.path)
        return lambda seed: pilot
    raise ValueError(f"unknown policy kind {spec.kind!r}")
