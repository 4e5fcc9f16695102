"""The fine-tuning loop of ``uav-finetune``, top to bottom (CleanRL style).

1. Build the policy: a ``uav_bc`` checkpoint's actor in a new ``uav_sac`` policy, or a new one.
2. Start the batched vector env on the training scenes (random training spawns).
3. Prefill the replay buffer (``--prefill`` transitions) with the start policy's samples, or
   with uniform random actions from scratch.
4. Loop: act (sample the tanh-Gaussian), step all envs, store the transitions, and run
   ``--updates_per_step`` SAC updates per env step on batches from the buffer (half from the
   demos with ``--offline.repo_id``); when fine-tuning, the first ``--critic_warmup_updates``
   train the critics only. Log, evaluate and checkpoint on their schedules.

A NaN/inf loss stops the run with :class:`~uav_lerobot.rl.sac.NonFiniteLossError` before it
touches the weights; the last checkpoint on disk stays the last good one.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from uav_lerobot.envs.frontier_shaping import FrontierShapingWrapper
from uav_lerobot.envs.observations import observation_space, resolve_observation_keys
from uav_lerobot.envs.vector import BatchedVectorEnv, Wrapper
from uav_lerobot.experts.shield_wrapper import ShieldWrapper
from uav_lerobot.rl import checkpoint as ckpt
from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.config import FinetuneConfig
from uav_lerobot.rl.curves import EVAL_COLUMNS, append_row, drop_rows_after, write_figure
from uav_lerobot.rl.evaluate import evaluate
from uav_lerobot.rl.frozen import (
    FEATURES,
    act_on_features,
    encode_features,
    encode_finals,
    feature_batch,
    feature_space,
)
from uav_lerobot.rl.layout import PRETRAINED, last_checkpoint
from uav_lerobot.rl.offline import load_demonstrations
from uav_lerobot.rl.policy import (
    act,
    encode_transitions,
    load_start_policy,
    new_policy,
    velocity_statistics,
)
from uav_lerobot.rl.sac import SACHyperparameters, SACUpdater
from uav_lerobot.sim.spec import DroneSpec

log = logging.getLogger(__name__)


@dataclass
class RunningStats:
    """Episode outcomes and update scalars since the last log row."""

    returns: list[float] = field(default_factory=list)
    coverage: list[float] = field(default_factory=list)
    success: list[bool] = field(default_factory=list)
    collided: list[bool] = field(default_factory=list)
    shield_interventions: int = 0
    shielded_steps: int = 0
    updates: dict[str, list[float]] = field(default_factory=dict)

    def add_update(self, scalars: dict[str, float]) -> None:
        """Remember one update's scalars."""
        for key, value in scalars.items():
            self.updates.setdefault(key, []).append(value)

    def count_shield(self, infos: dict[str, Any]) -> None:
        """Count one vector step's shielded env-steps and the shield's interventions (the
        envs whose episode ended report theirs in ``final_info``)."""
        for batch in (infos, infos.get("final_info", {})):
            if "shield_intervened" in batch:
                reported = batch["_shield_intervened"]
                self.shielded_steps += int(reported.sum())
                self.shield_interventions += int(batch["shield_intervened"][reported].sum())

    def row(self) -> dict[str, Any]:
        """Means for a ``curves.csv`` row (``None`` where nothing happened)."""

        def mean(values: list) -> float | None:
            return float(np.mean(values)) if values else None

        row: dict[str, Any] = {
            "episodes": len(self.returns),
            "return": mean(self.returns),
            "coverage": mean(self.coverage),
            "success_rate": mean(self.success),
            "collision_rate": mean(self.collided),
            "shield_rate": (
                self.shield_interventions / self.shielded_steps if self.shielded_steps else None
            ),
        }
        row.update({key: mean(values) for key, values in self.updates.items()})
        return row


@dataclass
class FinetuneResult:
    """Where a run left its outputs and how far it got."""

    output_dir: Path
    last_checkpoint: Path
    env_steps: int
    updates: int
    #: The best periodic evaluation's ``evaluations.csv`` row (``None`` without evaluations);
    #: its policy is in ``checkpoints/best/pretrained_model``.
    best: dict[str, Any] | None = None


def _env_wrappers(cfg: FinetuneConfig) -> tuple[Wrapper, ...]:
    """What wraps the training envs and the periodic evaluation's envs alike: the footprint
    shield with its reward weight, when ``--shield.margin`` is set."""
    if not cfg.shield.on:
        return ()
    return (partial(ShieldWrapper, config=cfg.shield, penalty=cfg.env.shield_weight),)


def _training_wrappers(cfg: FinetuneConfig) -> tuple[Wrapper, ...]:
    """What wraps the training envs: :func:`_env_wrappers`, then the frontier shaping when
    ``--env.frontier_shaping`` is set (evaluations keep the thesis's reward)."""
    if not cfg.env.frontier_shaping:
        return _env_wrappers(cfg)
    shaping = partial(FrontierShapingWrapper, weight=cfg.env.frontier_shaping, gamma=cfg.gamma)
    return (*_env_wrappers(cfg), shaping)


def _env_kwargs(cfg: FinetuneConfig, observations: str) -> dict[str, Any]:
    return {
        "scene": cfg.env.scene,
        "observations": observations,
        "controller": cfg.env.controller,
        "drone": DroneSpec(hull=cfg.env.hull),
        "spawn": "train",
        "time_limit_s": cfg.env.time_limit_s,
    }


def _hyperparameters(cfg: FinetuneConfig) -> SACHyperparameters:
    lr = cfg.learning_rate
    return SACHyperparameters(
        actor_lr=lr,
        critic_lr=lr if cfg.critic_lr is None else cfg.critic_lr,
        temperature_lr=lr if cfg.temperature_lr is None else cfg.temperature_lr,
        gamma=cfg.gamma,
        tau=cfg.tau,
        target_entropy=-2.0,
        grad_clip_norm=cfg.grad_clip_norm,
        reward_scale=cfg.reward_scale,
        bc_weight=cfg.offline.bc_weight,
    )


def _sample(
    buffer: ReplayBuffer, demos: ReplayBuffer | None, cfg: FinetuneConfig, rng: np.random.Generator
) -> dict[str, Any]:
    device = cfg.policy.device  # batches go to the networks' device (pinned for CUDA)
    steps = {"n_step": cfg.n_step, "gamma": cfg.gamma}
    if demos is None:
        return buffer.sample(cfg.batch_size, rng, device, **steps)
    n_demo = int(round(cfg.batch_size * cfg.offline.ratio))
    online = buffer.sample(cfg.batch_size - n_demo, rng, device, **steps)
    offline = demos.sample(n_demo, rng, device, **steps)

    def cat(a: Any, b: Any) -> Any:
        if isinstance(a, dict):
            return {k: cat(a[k], b[k]) for k in a}
        return torch.cat([a, b])

    return {**cat(online, offline), "demo_rows": n_demo}


def _finals(infos: dict[str, Any], done: np.ndarray) -> dict[int, dict[str, np.ndarray]]:
    return {int(e): infos["final_obs"][e] for e in np.flatnonzero(done)}


def finetune(cfg: FinetuneConfig) -> FinetuneResult:
    """Run (or resume) the fine-tuning described by ``cfg``; returns where its outputs are."""
    cfg.check_network_and_device()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    out = cfg.output_path
    out.mkdir(parents=True, exist_ok=True)
    curves_csv, evals_csv = out / "curves.csv", out / "evaluations.csv"
    if not cfg.resume and curves_csv.exists():
        raise FileExistsError(
            f"{out} already holds a run (curves.csv): pass --resume=true to continue it or "
            "choose another --output_dir"
        )

    # 1. The policy (and, when resuming, everything else the last checkpoint saved).
    resume_from = last_checkpoint(out) if cfg.resume else None
    layer_norm = cfg.critic_layer_norm
    if resume_from is not None:
        bundle = load_start_policy(
            resume_from / PRETRAINED, cfg.initial_temperature, layer_norm, cfg.policy.device
        )  # a uav_sac checkpoint: its own encoder layout
    elif cfg.from_scratch:
        bundle = None  # built after the random prefill, which gives the velocity statistics
    else:
        bundle = load_start_policy(
            cfg.policy.path,
            cfg.initial_temperature,
            layer_norm,
            cfg.policy.device,
            cfg.policy.shared_encoder,
        )
    observations = bundle.observations if bundle is not None else cfg.observations

    # 2. Demos (first: a bad dataset fails before any worker starts), envs, buffer.
    demos = None
    if cfg.offline.repo_id:
        space = observation_space(resolve_observation_keys(observations))  # the env's
        shaping = (cfg.env.frontier_shaping, cfg.gamma) if cfg.env.frontier_shaping else None
        demos = load_demonstrations(
            cfg.offline.repo_id, cfg.offline.root, space, cfg.progress, shaping
        )
    envs = BatchedVectorEnv(
        cfg.env.num_envs,
        _env_kwargs(cfg, observations),
        cfg.env.num_workers,
        cfg.env.spin_s,
        _training_wrappers(cfg),
    )
    n = cfg.env.num_envs
    frozen, device = cfg.policy.freeze_encoder, cfg.policy.device
    stored_space = envs.single_observation_space
    if frozen:  # the buffers hold the start policy's encoder features (rl/frozen.py)
        stored_space = feature_space(bundle)
        if demos is not None:
            demos = demos.map_observations(
                stored_space, lambda o: encode_features(bundle, o, device)
            )
    buffer = ReplayBuffer(cfg.buffer_size, stored_space, 2, n)
    counters = {
        "env_steps": 0,
        "updates": 0,
        "owed_updates": 0.0,
        "next_log": cfg.log_freq,
        "next_eval": cfg.eval.freq,
        "next_save": cfg.save_freq,
        "wall_s": 0.0,
    }
    updater = (
        SACUpdater(bundle.policy, _hyperparameters(cfg), freeze_encoder=frozen)
        if bundle is not None
        else None
    )
    if resume_from is not None:
        counters, restored = ckpt.load_training_state(resume_from, updater, rng, buffer)
        buffer.forget_pending()
        dropped = sum(drop_rows_after(f, counters["env_steps"]) for f in (curves_csv, evals_csv))
        ckpt.drop_best_after(out, counters["env_steps"])
        log.info(
            "resumed from %s at %d env steps (buffer %s; %d later CSV rows dropped)",
            resume_from,
            counters["env_steps"],
            "restored" if restored else "empty: refilled",
            dropped,
        )
    obs, _ = envs.reset(seed=cfg.seed + counters["env_steps"])
    stored = encode_features(bundle, obs, device) if frozen else obs
    buffer.start(stored)

    stats = RunningStats()
    episode_return = np.zeros(n)
    start_wall, start_steps, start_updates = (
        time.perf_counter(),
        counters["env_steps"],
        counters["updates"],
    )
    wall_before = counters["wall_s"]
    bar = tqdm(
        total=cfg.steps,
        initial=counters["env_steps"],
        unit="step",
        desc="uav-finetune",
        disable=not cfg.progress,
        dynamic_ncols=True,
    )
    prefill_target = counters["env_steps"] + (cfg.prefill if buffer.size == 0 else 0)
    last_saved: Path | None = resume_from

    def save() -> Path:
        return ckpt.save_checkpoint(
            out,
            counters["env_steps"],
            bundle,
            updater,
            counters,
            rng,
            cfg,
            buffer if cfg.save_buffer else None,
        )

    try:
        while counters["env_steps"] < cfg.steps:
            # 3./4. Act: random during a from-scratch prefill, else a policy sample.
            if bundle is None:
                actions = rng.uniform([0.0, -1.0], [1.0, 1.0], size=(n, 2)).astype(np.float32)
            elif frozen:
                actions = act_on_features(bundle, stored[FEATURES], True, device)
            else:
                actions = act(bundle, obs, stochastic=True, device=device)
            next_obs, rewards, terminations, truncations, infos = envs.step(actions)
            done = terminations | truncations
            finals = _finals(infos, done)
            if frozen:
                next_stored = encode_features(bundle, next_obs, device)
                finals = encode_finals(bundle, finals, device)
            else:
                next_stored = next_obs
            buffer.add(actions, rewards, terminations, truncations, next_stored, finals)
            episode_return += rewards
            stats.count_shield(infos)
            for e in np.flatnonzero(done):
                final = infos["final_info"]
                stats.returns.append(float(episode_return[e]))
                stats.coverage.append(float(final["coverage"][e]))
                stats.success.append(bool(final["is_success"][e]))
                stats.collided.append(bool(final["collided"][e]))
                episode_return[e] = 0.0
            obs, stored = next_obs, next_stored
            counters["env_steps"] += n
            bar.update(n)

            if bundle is None and counters["env_steps"] >= prefill_target:
                stats_v = velocity_statistics(buffer.obs, observations, buffer.rows)
                bundle = new_policy(
                    observations,
                    cfg.initial_temperature,
                    layer_norm,
                    {
                        "encoder": cfg.policy.encoder,
                        "map_pool": cfg.policy.map_pool,
                        "clearance_sectors": cfg.policy.clearance_sectors,
                        "flat_features": cfg.policy.flat_features,
                        "shared_encoder": cfg.policy.shared_encoder,
                        "feature_dim": cfg.feature_dim,
                        "hidden_dims": cfg.hidden_dims,
                        "encoder_dims": cfg.encoder_dims,
                        "encoder_depths": cfg.encoder_depths,
                    },
                    stats_v,
                    cfg.policy.device,
                )
                updater = SACUpdater(bundle.policy, _hyperparameters(cfg))

            # SAC updates, at --updates_per_step once the prefill is in.
            if updater is not None and counters["env_steps"] >= prefill_target:
                counters["owed_updates"] += n * cfg.updates_per_step
                while counters["owed_updates"] >= 1.0:
                    sampled = _sample(buffer, demos, cfg, rng)
                    batch = (
                        feature_batch(sampled) if frozen else encode_transitions(bundle, sampled)
                    )
                    warmup = (
                        not cfg.from_scratch and counters["updates"] < cfg.critic_warmup_updates
                    )
                    updater.hp.bc_weight = cfg.bc_weight_at(counters["updates"])
                    stats.add_update(updater.update(batch, update_actor=not warmup))
                    counters["updates"] += 1
                    counters["owed_updates"] -= 1.0

            now = time.perf_counter() - start_wall
            counters["wall_s"] = wall_before + now
            if counters["env_steps"] >= counters["next_log"]:
                row = {
                    "env_steps": counters["env_steps"],
                    "updates": counters["updates"],
                    "wall_s": round(counters["wall_s"], 1),
                    "env_steps_per_s": (counters["env_steps"] - start_steps) / max(now, 1e-9),
                    "updates_per_s": (counters["updates"] - start_updates) / max(now, 1e-9),
                    **stats.row(),
                }
                append_row(curves_csv, row)
                write_figure(curves_csv, out / "curves.png", out.name)
                bar.set_postfix(cov=row["coverage"], alpha=row.get("alpha"), refresh=False)
                stats = RunningStats()
                counters["next_log"] += cfg.log_freq
            if (
                cfg.eval.freq
                and bundle is not None
                and counters["env_steps"] >= counters["next_eval"]
            ):
                result = evaluate(
                    bundle,
                    cfg.eval.scene,
                    cfg.eval.starts,
                    cfg.eval.time_limit_s,
                    cfg.env.controller,
                    _env_wrappers(cfg),
                    cfg.env.hull,
                )
                row = result.row(counters["env_steps"])
                append_row(evals_csv, row, EVAL_COLUMNS)
                best = counters.get("best")
                if best is None or result.ranking() > tuple(best["ranking"]):
                    counters["best"] = {**row, "ranking": list(result.ranking())}
                    ckpt.save_best(out, bundle, counters["best"])
                counters["next_eval"] += cfg.eval.freq
            if bundle is not None and counters["env_steps"] >= counters["next_save"]:
                counters["next_save"] += cfg.save_freq
                last_saved = save()
        if bundle is None:
            raise ValueError(
                f"--steps={cfg.steps} ended inside the random prefill "
                f"(--prefill={cfg.prefill}): nothing was trained"
            )
        if last_saved is None or last_saved.name != f"{counters['env_steps']:09d}":
            last_saved = save()
    finally:
        bar.close()
        envs.close()
    return FinetuneResult(
        out, last_saved, counters["env_steps"], counters["updates"], counters.get("best")
    )
