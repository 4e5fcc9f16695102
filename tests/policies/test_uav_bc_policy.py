"""``uav_bc`` policy: the BC loss and its padding mask, action bounds, bit-exact reloads, and the
binned (categorical) head."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from lerobot.policies.factory import make_pre_post_processors
from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy, masked_regression_loss
from lerobot_policy_uav.networks import UAVBinnedActor, UAVNetworkSpec
from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

VELOCITY_STATS = {
    k: {"mean": torch.zeros(3), "std": torch.ones(3)}
    for k in ("observation.linear_velocity", "observation.angular_velocity")
}

B = 8


def _raw_batch(seed: int = 0) -> dict[str, torch.Tensor]:
    """A random env-encoded batch of every observation plus expert actions."""
    g = torch.Generator().manual_seed(seed)
    return {
        "observation.occupancy": torch.randint(0, 4, (B, 64, 64), generator=g).float(),
        "observation.semantic": torch.randint(0, 6, (B, 48, 64), generator=g).float(),
        "observation.depth_line": 4.0 * torch.rand(B, 64, generator=g),
        "observation.semantic_line": torch.randint(0, 6, (B, 64), generator=g).float(),
        "observation.linear_velocity": torch.randn(B, 3, generator=g),
        "observation.angular_velocity": torch.randn(B, 3, generator=g),
        "action": torch.stack([torch.rand(B, generator=g), 2 * torch.rand(B, generator=g) - 1], 1),
    }


def _policy(make_config, observations: str = "O6", **fields: object) -> UAVBCPolicy:
    torch.manual_seed(0)
    return UAVBCPolicy(make_config(observations, **fields))


def _fit(policy: UAVBCPolicy, batch: dict[str, torch.Tensor], steps: int) -> torch.Tensor:
    """Train ``policy`` on ``batch`` alone (Adam, lr 1e-3); its deterministic actions after."""
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
    for _ in range(steps):
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        return policy.actor.deterministic(batch)


def test_masked_regression_loss_ignores_padded_samples() -> None:
    predicted = torch.tensor([[0.5, 0.0], [0.0, 0.0], [1.0, 1.0]])
    target = torch.tensor([[0.0, 1.0], [9.0, 9.0], [1.0, 0.0]])
    loss, per_component = masked_regression_loss(
        predicted, target, torch.tensor([False, True, False])
    )
    torch.testing.assert_close(per_component, torch.tensor([0.25, 1.0]))
    torch.testing.assert_close(loss, torch.tensor(0.625))
    full, _ = masked_regression_loss(predicted, target)
    torch.testing.assert_close(full, (predicted - target).abs().mean())
    empty, _ = masked_regression_loss(predicted, target, torch.ones(3, 1, dtype=torch.bool))
    assert empty.item() == 0.0


def test_forward_is_the_masked_l1_of_the_deterministic_action(make_config) -> None:
    policy = _policy(make_config)
    pre, _ = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    batch = pre(_raw_batch())
    loss, info = policy.forward(batch)
    predicted = policy.actor.deterministic(batch)
    torch.testing.assert_close(loss, (predicted - batch["action"]).abs().mean())
    assert set(info) == {"l1_forward", "l1_yaw"}
    padded = dict(batch, action=batch["action"].clone())
    padded["action"][:3] = 100.0
    padded["action_is_pad"] = torch.tensor([True] * 3 + [False] * (B - 3))
    masked, _ = policy.forward(padded)
    torch.testing.assert_close(masked, (predicted[3:] - batch["action"][3:]).abs().mean())
    masked.backward()
    untrained = {n for n, p in policy.named_parameters() if p.grad is None}
    assert untrained == {"actor.log_std.weight", "actor.log_std.bias"}  # BC fits the mean only


def test_actions_are_deterministic_by_default_and_inside_the_box(make_config) -> None:
    policy = _policy(make_config).eval()
    pre, post = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    batch = pre(_raw_batch())
    action = post(policy.select_action(batch))
    assert action.shape == (B, 2)
    assert torch.equal(action, policy.actor.deterministic(batch))
    assert torch.equal(policy.predict_action_chunk(batch), action.unsqueeze(1))
    sampler = _policy(make_config, sample_actions=True).eval()
    samples = torch.stack([sampler.select_action(batch) for _ in range(4)])
    assert not torch.equal(samples[0], samples[1])
    for a in (action, samples.reshape(-1, 2)):
        assert (a[:, 0] >= 0).all() and (a[:, 0] <= 1).all()
        assert (a[:, 1] >= -1).all() and (a[:, 1] <= 1).all()


def test_sample_log_prob_is_the_squashed_gaussian_density(make_config) -> None:
    policy = _policy(make_config)
    actor = policy.actor
    batch = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)[0](_raw_batch())
    g = torch.Generator().manual_seed(1)
    action, log_prob = actor.sample(batch, generator=g)
    mean, log_std = actor(batch)
    # Invert the squash and apply the change of variables by hand.
    y = (action - actor.action_center) / actor.action_half_range
    u = torch.atanh(y.clamp(-1 + 1e-6, 1 - 1e-6))
    normal = torch.distributions.Normal(mean, log_std.exp())
    expected = (normal.log_prob(u) - torch.log(actor.action_half_range * (1 - y**2))).sum(-1)
    torch.testing.assert_close(log_prob, expected, rtol=1e-3, atol=1e-3)


def _save(policy: UAVBCPolicy, pre, post, path: Path) -> None:
    policy.save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)


@pytest.mark.parametrize("observations", ["O4", "O5", "O6"])
def test_reload_reproduces_actions_bit_exactly(
    observations: str, make_config, tmp_path: Path
) -> None:
    policy = _policy(make_config, observations).eval()
    pre, post = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    raw = _raw_batch(seed=5)
    before = post(policy.select_action(pre(dict(raw))))
    _save(policy, pre, post, tmp_path)
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= {p.name for p in tmp_path.iterdir()}
    config = UAVBCConfig.from_pretrained(tmp_path)
    reloaded = UAVBCPolicy.from_pretrained(tmp_path, config=config)
    pre2, post2 = make_pre_post_processors(config, pretrained_path=str(tmp_path))
    after = post2(reloaded.select_action(pre2(dict(raw))))
    assert torch.equal(before, after)
    assert config.observations == observations
    assert list(config.input_features) == list(policy.config.input_features)


def test_l2_loss_option_is_the_mean_squared_error(make_config) -> None:
    policy = _policy(make_config, loss="l2")
    pre, _ = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    batch = pre(_raw_batch())
    loss, info = policy.forward(batch)
    predicted = policy.actor.deterministic(batch)
    torch.testing.assert_close(loss, (predicted - batch["action"]).pow(2).mean())
    assert set(info) == {"l2_forward", "l2_yaw"}
    with pytest.raises(ValueError, match="l1 or l2"):
        make_config(loss="huber")


def test_a_box_below_zero_forward_lets_regression_reach_a_full_stop(make_config) -> None:
    # tanh never reaches its bound, so on the default box an L2 fit of "stop" (forward = 0)
    # labels stays above zero and the drone creeps on; with forward's low at -0.3 the same fit
    # crosses zero, which the env clips to a stop.
    def fitted_forward(action_low: tuple[float, float]) -> torch.Tensor:
        policy = _policy(make_config, loss="l2", action_low=action_low)
        pre, _ = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
        raw = _raw_batch()
        raw["action"][:, 0] = 0.0
        batch = pre(raw)
        return _fit(policy, batch, steps=150)[:, 0]

    assert (fitted_forward((0.0, -1.0)) > 0.0).all()
    assert (fitted_forward((-0.3, -1.0)) <= 0.0).mean(dtype=torch.float32) >= 0.5


def test_sample_and_mean_is_sample_plus_the_deterministic_action(make_config) -> None:
    policy = _policy(make_config)
    batch = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)[0](_raw_batch())
    action, log_prob, mean_action = policy.actor.sample_and_mean(
        batch, generator=torch.Generator().manual_seed(3)
    )
    expected = policy.actor.sample(batch, generator=torch.Generator().manual_seed(3))
    assert torch.equal(action, expected[0]) and torch.equal(log_prob, expected[1])
    assert torch.equal(mean_action, policy.actor.deterministic(batch))


# ---------------------------------------------------------------------- head=bins
@given(
    forward=st.floats(0.0, 1.0),
    yaw=st.floats(-1.0, 1.0),
    bins=st.tuples(st.integers(2, 9), st.integers(2, 21)),
)
@settings(max_examples=200, deadline=None)
def test_bins_map_each_action_to_the_class_of_the_nearest_centre(
    forward: float, yaw: float, bins: tuple[int, int]
) -> None:
    actor = UAVBinnedActor(UAVNetworkSpec(), forward_bins=bins[0], yaw_bins=bins[1])
    action = torch.tensor([[forward, yaw]])
    index = actor.classes(action)
    # Nearest per component: no other centre is closer than the chosen one on either axis.
    chosen = actor.centres[index][0]
    gaps = (actor.centres - action).abs()
    assert (gaps[:, 0].min() - (chosen[0] - forward).abs()).abs() < 1e-6
    assert (gaps[:, 1].min() - (chosen[1] - yaw).abs()).abs() < 1e-6
    # Each centre is its own class, and the box's corners (stop, full turns) are centres.
    assert torch.equal(actor.classes(actor.centres), torch.arange(bins[0] * bins[1]))
    corners = torch.tensor([[0.0, -1.0], [0.0, 1.0], [1.0, -1.0], [1.0, 1.0], [0.0, 0.0]])
    if bins[1] % 2 == 1:  # an odd yaw count has an exact "no turn"
        assert torch.allclose(actor.centres[actor.classes(corners)], corners)


def test_binned_forward_is_the_masked_cross_entropy_of_the_expert_class(make_config) -> None:
    policy = _policy(make_config, "O4", head="bins", forward_bins=5, yaw_bins=9)
    pre, _ = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    batch = pre(_raw_batch())
    loss, info = policy.forward(batch)
    logits = policy.actor(batch)
    assert logits.shape == (B, 45)
    expected = torch.nn.functional.cross_entropy(logits, policy.actor.classes(batch["action"]))
    torch.testing.assert_close(loss, expected)
    assert set(info) == {"ce", "accuracy", "l1_forward", "l1_yaw"}
    padded = dict(batch, action=batch["action"].clone())
    padded["action_is_pad"] = torch.tensor([True] * 3 + [False] * (B - 3))
    padded["action"][:3] = torch.tensor([0.0, -1.0])
    masked, _ = policy.forward(padded)
    tail = torch.nn.functional.cross_entropy(logits[3:], policy.actor.classes(batch["action"][3:]))
    torch.testing.assert_close(masked, tail)


def test_binned_actions_are_class_centres_inside_the_box(make_config) -> None:
    policy = _policy(make_config, "O4", head="bins").eval()
    pre, post = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    batch = pre(_raw_batch())
    action = post(policy.select_action(batch))
    centres = policy.actor.centres
    assert ((action[:, None, :] - centres[None]).abs().sum(-1).min(dim=1).values == 0).all()
    sampler = _policy(make_config, "O4", head="bins", sample_actions=True).eval()
    sample, log_p = sampler.actor.sample(batch, generator=torch.Generator().manual_seed(0))
    assert (log_p <= 0).all() and sample.shape == (B, 2)
    for a in (action, sample):
        assert (a[:, 0] >= 0).all() and (a[:, 0] <= 1).all()
        assert (a[:, 1] >= -1).all() and (a[:, 1] <= 1).all()


def test_bins_keep_a_mode_where_regression_averages_left_and_right(make_config) -> None:
    # The expert turns in place left in some visits of a state and right in others: an L2
    # regression learns the mean (no turn, i.e. hovering on the spot), the categorical head
    # one of the two full turns.
    def fitted(**fields: object) -> torch.Tensor:
        policy = _policy(make_config, "O4", **fields)
        pre, _ = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
        one = {k: v[:1].expand(2 * B, *v.shape[1:]).clone() for k, v in _raw_batch().items()}
        one["action"] = torch.tensor([[0.0, 1.0]] * (B + 1) + [[0.0, -1.0]] * (B - 1))
        batch = pre(one)
        return _fit(policy, batch, steps=80)[0]

    regression = fitted(loss="l2", action_low=(-0.3, -1.0))
    assert abs(regression[1].item()) < 0.3
    binned = fitted(head="bins")
    assert binned.tolist() == [0.0, 1.0]


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"head": "mixture"}, "head must be one of gaussian, bins"),
        ({"head": "bins", "yaw_bins": 1}, "yaw_bins >= 2"),
    ],
)
def test_bad_head_settings_are_refused(make_config, fields: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_config(**fields)


def test_a_binned_checkpoint_reloads_bit_exactly(make_config, tmp_path: Path) -> None:
    policy = _policy(make_config, "O4", head="bins", yaw_bins=11).eval()
    pre, post = make_uav_bc_pre_post_processors(policy.config, VELOCITY_STATS)
    raw = _raw_batch(seed=5)
    before = post(policy.select_action(pre(dict(raw))))
    _save(policy, pre, post, tmp_path)
    config = UAVBCConfig.from_pretrained(tmp_path)
    assert (config.head, config.yaw_bins) == ("bins", 11)
    reloaded = UAVBCPolicy.from_pretrained(tmp_path, config=config)
    pre2, post2 = make_pre_post_processors(config, pretrained_path=str(tmp_path))
    assert torch.equal(before, post2(reloaded.select_action(pre2(dict(raw)))))
