"""SAC's losses, update, target networks and NaN guard, on a small uav_sac policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from uav_lerobot.rl.policy import encode, env_batch, new_policy
from uav_lerobot.rl.sac import (
    NonFiniteLossError,
    SACHyperparameters,
    SACUpdater,
    batch_critic_loss,
    bc_loss,
    critic_loss,
    sac_losses,
    soft_next_value,
)

SMALL = {"feature_dim": 8, "hidden_dims": (32, 32), "encoder_dims": (8,), "encoder_depths": (1,)}
#: uav_sac's two layouts: the default (CNN, projected 1-D inputs, critics on the actor's
#: encoder) and the thesis's (ConvNeXt, raw 1-D inputs, an encoder per network).
LAYOUTS = {
    "shared": {},
    "thesis": {"encoder": "convnext_gap", "flat_features": 0, "shared_encoder": False},
}


def _env_obs(batch: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "occupancy": rng.integers(0, 4, (batch, 64, 64)).astype(np.uint8),
        "depth_line": rng.uniform(0.2, 4.0, (batch, 64)).astype(np.float32),
        "semantic_line": rng.integers(0, 6, (batch, 64)).astype(np.uint8),
    }


@pytest.fixture(params=list(LAYOUTS))
def bundle(request):
    torch.manual_seed(0)
    network = {**SMALL, **LAYOUTS[request.param]}
    return new_policy("O4", temperature=0.2, critic_layer_norm=False, network=network)


@pytest.fixture
def shared_bundle():
    torch.manual_seed(0)
    return new_policy("O4", temperature=0.2, critic_layer_norm=False, network=SMALL)


def _snapshot(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in module.state_dict().items()}


def _changed(module: torch.nn.Module, before: dict[str, torch.Tensor]) -> set[str]:
    return {k for k, v in module.state_dict().items() if not torch.equal(v, before[k])}


def _batch(bundle, batch: int = 16, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed + 100)
    return {
        "observation": encode(bundle, env_batch(_env_obs(batch, seed))),
        "next_observation": encode(bundle, env_batch(_env_obs(batch, seed + 1))),
        "action": torch.from_numpy(rng.uniform([0, -1], [1, 1], (batch, 2)).astype(np.float32)),
        "reward": torch.from_numpy(rng.normal(size=batch).astype(np.float32)),
        "terminated": torch.from_numpy((rng.random(batch) < 0.3).astype(np.float32)),
    }


def test_critic_target_is_the_reward_when_gamma_is_zero(bundle) -> None:
    batch = _batch(bundle)
    policy = bundle.policy
    loss, _, q = critic_loss(
        policy,
        batch["observation"],
        batch["action"],
        batch["reward"],
        batch["next_observation"],
        batch["terminated"],
        gamma=0.0,
    )
    expected = sum(((q[i] - batch["reward"]) ** 2).mean() for i in range(q.shape[0]))
    torch.testing.assert_close(loss, expected)
    assert q.shape == (2, 16)


def test_terminal_transitions_do_not_bootstrap(bundle) -> None:
    batch = _batch(bundle)
    batch["terminated"] = torch.ones(16)
    policy = bundle.policy
    with torch.no_grad():
        policy.critic_target.heads[0][-1].bias.fill_(1e6)  # a huge target Q must not leak in
        loss_far, _, q = critic_loss(
            policy,
            batch["observation"],
            batch["action"],
            batch["reward"],
            batch["next_observation"],
            batch["terminated"],
            gamma=0.99,
        )
    expected = sum(((q[i] - batch["reward"]) ** 2).mean() for i in range(2))
    torch.testing.assert_close(loss_far, expected)


def test_an_n_step_batch_bootstraps_with_its_own_discount(shared_bundle) -> None:
    # The batch's discount (gamma^m per row, m the steps its chain took) replaces gamma.
    batch = _batch(shared_bundle)
    batch["terminated"] = torch.zeros(16)
    discount = torch.where(torch.arange(16) < 8, 0.9, 0.9**3)
    policy = shared_bundle.policy
    torch.manual_seed(1)  # a' ~ pi(s') is sampled: the same draws for the loss and the check
    loss, _, q = batch_critic_loss(policy, {**batch, "discount": discount}, gamma=0.99)
    with torch.no_grad():
        torch.manual_seed(1)
        value = soft_next_value(policy, batch["next_observation"])
    target = batch["reward"] + discount * value
    expected = sum(((q[i] - target) ** 2).mean() for i in range(2))
    torch.testing.assert_close(loss, expected)


def test_updates_fit_the_critic_and_move_targets_by_tau(bundle) -> None:
    batch = _batch(bundle)
    hp = SACHyperparameters(actor_lr=1e-3, critic_lr=1e-3, temperature_lr=1e-3, tau=0.1)
    updater = SACUpdater(bundle.policy, hp)
    policy = bundle.policy
    target_before = [p.clone() for p in policy.critic_target.parameters()]
    first = updater.update(batch)
    online_after = list(policy.critic.parameters())
    for t0, t1, p in zip(
        target_before, policy.critic_target.parameters(), online_after, strict=True
    ):
        torch.testing.assert_close(t1, 0.9 * t0 + 0.1 * p)
    for _ in range(60):
        last = updater.update(batch)
    assert last["critic_loss"] < 0.5 * first["critic_loss"]
    assert set(first) == {
        "critic_loss",
        "actor_loss",
        "temperature_loss",
        "q_mean",
        "entropy",
        "alpha",
    }


def test_temperature_rises_when_entropy_is_below_target(bundle) -> None:
    policy = bundle.policy
    with torch.no_grad():
        policy.actor.log_std.bias.fill_(-20.0)  # near-deterministic: entropy far below target
    updater = SACUpdater(policy, SACHyperparameters(temperature_lr=1e-2))
    alpha0 = policy.temperature.item()
    for _ in range(5):
        updater.update(_batch(bundle))
    assert policy.temperature.item() > alpha0


def test_policy_forward_reports_the_same_losses(bundle) -> None:
    batch = _batch(bundle)
    torch.manual_seed(7)  # the same action samples in both
    total, info = bundle.policy.forward({**batch, "gamma": 0.99})
    torch.manual_seed(7)
    losses = sac_losses(bundle.policy, batch, gamma=0.99, target_entropy=-2.0)
    assert math.isclose(info["critic_loss"], losses.critic.item(), rel_tol=1e-6)
    assert math.isclose(
        total.item(), (losses.critic + losses.actor + losses.temperature).item(), rel_tol=1e-5
    )


def test_a_nan_loss_stops_before_touching_the_weights(bundle) -> None:
    batch = _batch(bundle)
    batch["reward"][3] = float("nan")
    updater = SACUpdater(bundle.policy, SACHyperparameters(critic_lr=1e-2, actor_lr=1e-2))
    before = {k: v.clone() for k, v in bundle.policy.state_dict().items()}
    with pytest.raises(NonFiniteLossError, match="critic loss is nan"):
        updater.update(batch)
    for key, value in bundle.policy.state_dict().items():
        assert torch.equal(value, before[key]), key


def test_critic_warmup_leaves_actor_and_temperature_alone(bundle) -> None:
    policy = bundle.policy
    updater = SACUpdater(
        policy, SACHyperparameters(actor_lr=1e-2, critic_lr=1e-2, temperature_lr=1e-2)
    )
    actor = {k: v.clone() for k, v in policy.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in policy.critic.state_dict().items()}
    alpha = policy.log_alpha.item()
    updater.update(_batch(bundle), update_actor=False)
    assert all(torch.equal(v, actor[k]) for k, v in policy.actor.state_dict().items())
    assert policy.log_alpha.item() == alpha
    assert any(not torch.equal(v, critic[k]) for k, v in policy.critic.state_dict().items())
    updater.update(_batch(bundle))
    assert any(not torch.equal(v, actor[k]) for k, v in policy.actor.state_dict().items())


def test_bc_loss_is_the_mse_on_the_demo_rows_only(bundle) -> None:
    batch = _batch(bundle, batch=16)
    policy, obs = bundle.policy, batch["observation"]
    with torch.no_grad():
        mu = policy.actor.deterministic(obs)
        assert bc_loss(mu, batch["action"], 0) is None
        loss = bc_loss(mu, batch["action"], 6)
    expected = ((mu[-6:] - batch["action"][-6:]) ** 2).mean()
    assert loss.item() == pytest.approx(expected.item(), rel=1e-5)


def test_bc_weight_pulls_the_actor_to_the_demo_actions(bundle) -> None:
    # With only the BC term mattering (a tiny SAC learning rate is not enough to hide it, so
    # compare against the same updates without it), the demo rows' error falls faster.
    def error_after(weight: float) -> float:
        torch.manual_seed(0)
        b = new_policy("O4", temperature=0.2, critic_layer_norm=False, network=SMALL)
        updater = SACUpdater(b.policy, SACHyperparameters(actor_lr=3e-3, bc_weight=weight))
        batch = {**_batch(b, batch=32), "demo_rows": 16}
        for _ in range(30):
            scalars = updater.update(batch)
        assert ("bc_loss" in scalars) and math.isfinite(scalars["bc_loss"])
        with torch.no_grad():
            mu = b.policy.actor.deterministic(batch["observation"])
            return bc_loss(mu, batch["action"], 16).item()

    assert error_after(10.0) < 0.5 * error_after(0.0)


def test_the_shared_layout_trains_the_actors_encoder_with_the_critic_loss_alone(
    shared_bundle,
) -> None:
    policy = shared_bundle.policy
    assert policy.config.shared_encoder and policy.critic.encoder is None
    assert policy.critic_target.encoder is None
    groups = policy.get_optim_params()
    encoder = {id(p) for p in policy.actor.encoder.parameters()}
    assert encoder <= {id(p) for p in groups["critic"]}
    assert not encoder & {id(p) for p in groups["actor"]}
    # The actor's loss alone (critic lr 0) moves the actor's head but neither the encoder nor
    # the Q heads: it reads the encoder's features detached and Q frozen.
    updater = SACUpdater(policy, SACHyperparameters(actor_lr=1e-2, critic_lr=0.0))
    encoder_before, critic_before = _snapshot(policy.actor.encoder), _snapshot(policy.critic)
    actor_before = _snapshot(policy.actor)
    updater.update(_batch(shared_bundle))
    assert not _changed(policy.actor.encoder, encoder_before)
    assert not _changed(policy.critic, critic_before)
    assert _changed(policy.actor, actor_before)
    # The critic's loss moves the shared encoder.
    updater = SACUpdater(policy, SACHyperparameters(actor_lr=0.0, critic_lr=1e-2))
    updater.update(_batch(shared_bundle))
    assert _changed(policy.actor.encoder, encoder_before)


def test_the_shared_layout_bootstraps_from_the_online_encoder_and_the_target_heads(
    shared_bundle,
) -> None:
    policy = shared_bundle.policy
    batch = _batch(shared_bundle)
    torch.manual_seed(3)
    value = soft_next_value(policy, batch["next_observation"])
    with torch.no_grad():
        features = policy.actor.encoder(batch["next_observation"])
        torch.manual_seed(3)
        action, log_prob, _ = policy.actor.sample_and_mean_from_features(features)
        q = policy.critic_target.q_values(features, action).min(dim=0).values
    torch.testing.assert_close(value, q - policy.temperature * log_prob)


def test_the_critic_warmup_keeps_a_shared_encoder_frozen(shared_bundle) -> None:
    policy = shared_bundle.policy
    updater = SACUpdater(policy, SACHyperparameters(critic_lr=1e-2))
    encoder, heads = _snapshot(policy.actor.encoder), _snapshot(policy.critic)
    updater.update(_batch(shared_bundle), update_actor=False)
    assert not _changed(policy.actor.encoder, encoder)
    assert _changed(policy.critic, heads)
