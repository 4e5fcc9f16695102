"""The learner's network and device options: bad input refused before anything is written, and
the updates on a CUDA GPU (skipped where there is none)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from uav_lerobot.rl import cli
from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.config import resolve_device
from uav_lerobot.rl.policy import encode, encode_transitions, new_policy, velocity_statistics
from uav_lerobot.rl.sac import SACHyperparameters, SACUpdater

HAS_CUDA = torch.cuda.is_available()
SMALL = {"feature_dim": 16, "hidden_dims": (32,), "encoder_dims": (8, 16), "encoder_depths": (1,)}


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--policy.encoder=resnet"], "--policy.encoder='resnet': use one of cnn, convnext_gap"),
        (["--updates_per_step=0"], "--updates_per_step must be > 0, got 0"),
        (["--updates_per_step=-0.5"], "--updates_per_step must be > 0, got -0.5"),
        (["--policy.map_pool=3"], "--policy.map_pool must be one of 1, 2, got 3"),
        (["--policy.clearance_sectors=2"], "--policy.clearance_sectors must be 0 (off) or"),
        (["--n_step=0"], "--n_step must be >= 1, got 0"),
        (["--policy.device=tpu"], "--policy.device='tpu': use cpu, cuda, cuda:N or mps"),
        (["--policy.device=cpu:1"], "use cpu, cuda, cuda:N or mps"),
        pytest.param(
            ["--policy.device=cuda"],
            "no CUDA GPU is visible on this machine",
            marks=pytest.mark.skipif(HAS_CUDA, reason="this machine has a CUDA GPU"),
        ),
    ],
)
def test_bad_learner_options_are_refused_in_one_line_before_any_output(
    flags: list[str], message: str, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "run"
    argv = ["--from-scratch=true", f"--output_dir={out}", "--progress=false", *flags]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uav-finetune: error: ") and message in err
    assert "\n" not in err and "Traceback" not in err
    assert not out.exists()


def test_resolve_device_names_what_the_machine_has() -> None:
    assert resolve_device("cpu") == "cpu"
    with pytest.raises(ValueError, match="use cpu, cuda, cuda:N or mps"):
        resolve_device("gpu")
    if HAS_CUDA:
        count = torch.cuda.device_count()
        with pytest.raises(ValueError, match=f"this machine has {count} CUDA GPU"):
            resolve_device(f"cuda:{count}")


def _filled_buffer(bundle, rows: int = 64) -> ReplayBuffer:
    from uav_lerobot.envs.observations import observation_space, resolve_observation_keys

    space = observation_space(resolve_observation_keys(bundle.observations))
    buffer = ReplayBuffer(4 * rows, space, 2, num_envs=4)
    rng = np.random.default_rng(0)
    space.seed(0)

    def frames() -> dict[str, np.ndarray]:
        return {k: np.stack([s.sample() for _ in range(4)]) for k, s in space.spaces.items()}

    buffer.start(frames())
    for _ in range(rows // 4):
        actions = rng.uniform([0, -1], [1, 1], (4, 2)).astype(np.float32)
        rewards = rng.normal(size=4).astype(np.float32)
        buffer.add(actions, rewards, np.zeros(4, bool), np.zeros(4, bool), frames(), {})
    return buffer


@pytest.mark.parametrize(("observations", "map_pool"), [("O4", 2), ("O4", 1), ("O6", 2)])
def test_transitions_encoded_in_one_pass_equal_two_separate_encodings(
    observations: str, map_pool: int
) -> None:
    buffer = _filled_buffer(SimpleNamespace(observations=observations))
    stats = velocity_statistics(buffer.obs, observations, 16)  # O6 normalises its velocities
    bundle = new_policy(observations, 0.2, False, {**SMALL, "map_pool": map_pool}, stats)
    batch = buffer.sample(16, np.random.default_rng(2))
    encoded = encode_transitions(bundle, batch)
    for side in ("observation", "next_observation"):
        alone = {k: v for k, v in encode(bundle, batch[side]).items() if k.startswith("observ")}
        assert encoded[side].keys() == alone.keys() == set(batch[side])
        for key, value in alone.items():
            assert torch.equal(encoded[side][key], value), (side, key)
            assert encoded[side][key].stride() == value.stride(), (side, key)  # channels-last kept
    assert torch.equal(encoded["action"], batch["action"])


def test_a_new_policy_with_the_clearance_input_encodes_and_learns_from_the_buffer() -> None:
    from lerobot_policy_uav.clearance import CLEARANCE_KEY

    buffer = _filled_buffer(SimpleNamespace(observations="O7"))
    torch.manual_seed(0)
    bundle = new_policy("O7", 0.2, True, {**SMALL, "clearance_sectors": 16})
    assert bundle.policy.config.clearance_sectors == 16
    batch = encode_transitions(bundle, buffer.sample(16, np.random.default_rng(2)))
    for side in ("observation", "next_observation"):
        assert batch[side][CLEARANCE_KEY].shape == (16, 16)
    flat = bundle.policy.actor.encoder.flat
    before = flat.weight.detach().clone()
    updater = SACUpdater(bundle.policy, SACHyperparameters(3e-4, 3e-4, 3e-4))
    assert np.isfinite(updater.update(batch)["critic_loss"])
    # The critic loss trains the shared encoder, the clearance columns of its projection too.
    assert not torch.equal(flat.weight[:, -16:], before[:, -16:])


@pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA GPU (none on this machine)")
def test_updates_on_a_cuda_gpu_match_the_cpu_from_a_host_buffer() -> None:
    torch.manual_seed(0)
    cpu = new_policy("O4", 0.2, False, SMALL)
    torch.manual_seed(0)
    gpu = new_policy("O4", 0.2, False, SMALL, device="cuda")
    buffer = _filled_buffer(cpu)
    rows = buffer.sample_rows(32, np.random.default_rng(1))
    on_gpu = buffer.batch(rows, "cuda")
    assert on_gpu["observation"]["observation.occupancy"].device.type == "cuda"
    assert buffer.obs["occupancy"].__class__ is np.ndarray  # the buffer stays on the host
    losses = {}
    for name, bundle, batch in (("cpu", cpu, buffer.batch(rows)), ("cuda", gpu, on_gpu)):
        # gamma 0: the critic's target is the reward, free of the action samples' RNG.
        updater = SACUpdater(bundle.policy, SACHyperparameters(3e-4, 3e-4, 3e-4, gamma=0.0))
        losses[name] = updater.update(encode_transitions(bundle, batch))["critic_loss"]
    assert all(p.device.type == "cuda" for p in gpu.policy.parameters())
    assert losses["cuda"] == pytest.approx(losses["cpu"], rel=1e-3)


def _frozen_run_args(bc: Path, out: Path, *extra: str) -> list[str]:
    return [
        f"--policy.path={bc}",
        "--policy.freeze_encoder=true",
        "--env.scene=tiny",
        "--env.time_limit_s=20",
        "--env.num_envs=4",
        "--env.num_workers=0",
        "--steps=400",
        "--prefill=200",
        "--updates_per_step=0.25",
        "--critic_warmup_updates=10",
        "--batch_size=32",
        "--buffer_size=2000",
        "--eval.freq=0",
        "--log_freq=200",
        "--save_freq=400",
        "--threads=1",
        "--progress=false",
        f"--output_dir={out}",
        *extra,
    ]


def test_a_frozen_encoder_run_stores_features_and_trains_the_heads_alone(
    tmp_path: Path, make_bc_checkpoint, capsys
) -> None:
    from safetensors.torch import load_file

    bc = make_bc_checkpoint("O4", tmp_path / "bc")
    out = tmp_path / "frozen"
    assert cli.main(_frozen_run_args(bc, out, "--n_step=3")) == 0  # n-step on stored features
    assert "400 env steps, 51 updates" in capsys.readouterr().out
    last = out / "checkpoints" / "last"
    start = load_file(bc / "model.safetensors")
    tuned = load_file(last / "pretrained_model" / "model.safetensors")
    encoder = [k for k in start if k.startswith("actor.encoder.")]
    assert encoder and all(torch.equal(tuned[k], start[k]) for k in encoder)
    heads = [k for k in start if k.startswith("actor.") and k not in encoder]
    assert any(not torch.equal(tuned[k], start[k]) for k in heads)
    with np.load(last / "training_state" / "replay_buffer.npz") as stored:
        assert set(k for k in stored.files if k.startswith("obs/")) == {"obs/features"}
        assert stored["obs/features"].shape[1] == 128 + 64  # map features + projected lines


def test_features_give_the_actions_the_observations_give(make_bc_checkpoint, tmp_path) -> None:
    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.rl.frozen import FEATURES, act_on_features, encode_features
    from uav_lerobot.rl.policy import act, load_start_policy

    bundle = load_start_policy(make_bc_checkpoint("O4", tmp_path / "bc"), 0.01, False)
    env = ExploreEnv(scene="tiny", observations="O4")
    frames = [env.reset(seed=1)[0]] + [env.step(np.array([0.5, 0.3]))[0] for _ in range(3)]
    obs = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    features = encode_features(bundle, obs)[FEATURES]
    np.testing.assert_array_equal(
        act_on_features(bundle, features, stochastic=False), act(bundle, obs, stochastic=False)
    )


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--from-scratch=true"], "keeps a trained encoder: give --policy.path"),
        (["--policy.shared_encoder=false"], "it needs --policy.shared_encoder=true"),
    ],
)
def test_a_frozen_encoder_needs_a_trained_shared_one(flags, message, tmp_path, capsys) -> None:
    argv = ["--policy.freeze_encoder=true", f"--output_dir={tmp_path / 'run'}", *flags]
    if "--from-scratch=true" not in flags:
        argv.append(f"--policy.path={tmp_path}")
    assert cli.main(argv) == 2
    assert message in capsys.readouterr().err


def test_learning_rates_reward_scale_and_layer_norm_reach_the_update() -> None:
    from uav_lerobot.rl.config import FinetuneConfig, OfflineSection, PolicySection
    from uav_lerobot.rl.finetune import _hyperparameters

    cfg = FinetuneConfig(from_scratch=True, critic_lr=1e-4, temperature_lr=3e-3, reward_scale=0.1)
    hp = _hyperparameters(cfg)
    assert (hp.actor_lr, hp.critic_lr, hp.temperature_lr, hp.reward_scale) == (
        3e-4,
        1e-4,
        3e-3,
        0.1,
    )
    assert not cfg.critic_layer_norm
    assert FinetuneConfig(
        from_scratch=True, offline=OfflineSection(repo_id="a/b")
    ).critic_layer_norm
    forced = PolicySection(critic_layer_norm=True)
    assert FinetuneConfig(from_scratch=True, policy=forced).critic_layer_norm
    for flag, bad in (("critic_lr", 0.0), ("temperature_lr", -1.0), ("reward_scale", 0.0)):
        with pytest.raises(ValueError, match=f"--{flag} must be > 0"):
            FinetuneConfig(from_scratch=True, **{flag: bad})


def test_the_reward_scale_scales_the_critics_target() -> None:
    from uav_lerobot.rl.sac import batch_critic_loss

    torch.manual_seed(0)
    bundle = new_policy("O4", 0.2, False, SMALL)
    buffer = _filled_buffer(bundle)
    batch = encode_transitions(bundle, buffer.sample(16, np.random.default_rng(0)))
    hp = SACHyperparameters(0.0, 0.0, 0.0, gamma=0.0, reward_scale=10.0)
    with torch.no_grad():
        _, _, q = batch_critic_loss(bundle.policy, batch, 0.0)
    scalars = SACUpdater(bundle.policy, hp).update(batch)
    expected = sum(((q[i] - 10.0 * batch["reward"]) ** 2).mean() for i in range(2))
    assert scalars["critic_loss"] == pytest.approx(expected.item(), rel=1e-5)
