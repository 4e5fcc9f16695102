"""uav-finetune end to end: outputs, resume, the NaN stop, and (slow) SAC really learning."""

from __future__ import annotations

import copy
import csv
import json
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch

from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import ShieldWrapper
from uav_lerobot.rl import checkpoint as ckpt
from uav_lerobot.rl import cli
from uav_lerobot.rl import evaluate as evaluate_module
from uav_lerobot.rl.buffer import ReplayBuffer
from uav_lerobot.rl.config import EvalSection, FinetuneConfig
from uav_lerobot.rl.curves import append_row
from uav_lerobot.rl.evaluate import evaluate
from uav_lerobot.rl.layout import last_checkpoint
from uav_lerobot.rl.policy import act, load_start_policy, new_policy

OPEN_ROOM = str(Path(__file__).with_name("open_room.yaml"))
SMALL_NET = [
    "--feature_dim=16",
    "--hidden_dims=[64,64]",
    "--encoder_dims=[8,16]",
    "--encoder_depths=[1,1]",
]


def _args(out: Path, **overrides: object) -> list[str]:
    flags = {
        "from_scratch": "true",
        "observations": "O4",
        "env.scene": OPEN_ROOM,
        "env.time_limit_s": 15,
        "env.num_envs": 4,
        "env.num_workers": 1,
        "steps": 800,
        "prefill": 200,
        "updates_per_step": 0.25,
        "batch_size": 32,
        "buffer_size": 4000,
        "eval.scene": OPEN_ROOM,
        "eval.starts": 2,
        "eval.freq": 400,
        "eval.time_limit_s": 5,
        "log_freq": 200,
        "save_freq": 400,
        "threads": 1,
        "progress": "false",
        "output_dir": out,
    }
    flags.update(overrides)
    return [
        f"--{k.replace('_', '-') if k == 'from_scratch' else k}={v}" for k, v in flags.items()
    ] + SMALL_NET


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_a_run_writes_checkpoints_curves_and_evaluations(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert cli.main(_args(out)) == 0
    assert "800 env steps, 151 updates" in capsys.readouterr().out
    rows = _rows(out / "curves.csv")
    assert [int(r["env_steps"]) for r in rows] == [200, 400, 600, 800]
    assert all(r["coverage"] != "" and float(r["episodes"]) > 0 for r in rows)
    assert float(rows[-1]["updates"]) == 151 and rows[-1]["critic_loss"] != ""
    assert (out / "curves.png").stat().st_size > 10_000
    evals = _rows(out / "evaluations.csv")
    assert [int(r["env_steps"]) for r in evals] == [400, 800]
    assert all(0.0 <= float(r["coverage"]) <= 1.0 for r in evals)
    last = last_checkpoint(out)
    assert last.name == "000000800"
    model = last / "pretrained_model"
    assert json.loads((model / "config.json").read_text())["type"] == "uav_sac"
    saved = json.loads((model / "train_config.json").read_text())
    assert saved["steps"] == 800 and saved["from_scratch"] is True
    # Only the newest checkpoint keeps the (large) replay buffer.
    assert (last / "training_state" / "replay_buffer.npz").exists()
    assert not (out / "checkpoints/000000400/training_state/replay_buffer.npz").exists()


def test_a_shielded_run_flies_through_the_shield_and_logs_how_often(tmp_path: Path) -> None:
    """Random prefill in the open room: bare, 15 s episodes mostly end in a wall; through the
    shield none does, and curves.csv says which share of steps the shield changed."""
    flags = {"steps": 480, "log_freq": 240, "save_freq": 480, "eval.freq": 0}
    out = tmp_path / "run"
    shield = {"shield.margin": 0.1, "shield.turn_steps": 12, "shield.turn_room": 0.05}
    assert cli.main(_args(out, **flags, **shield)) == 0
    rows = _rows(out / "curves.csv")
    assert [int(r["episodes"]) for r in rows] == [4, 4]  # all four last their 15 s
    assert all(float(r["collision_rate"]) == 0.0 for r in rows)
    assert all(0.0 < float(r["shield_rate"]) <= 1.0 for r in rows)
    saved = json.loads((last_checkpoint(out) / "pretrained_model/train_config.json").read_text())
    assert saved["shield"] == {"margin": 0.1, "turn_steps": 12, "held_turn": 0.0, "turn_room": 0.05}
    bare = tmp_path / "bare"
    assert cli.main(_args(bare, **flags)) == 0
    bare_rows = _rows(bare / "curves.csv")
    assert any(float(r["collision_rate"]) > 0.5 for r in bare_rows)
    assert all(r["shield_rate"] == "" for r in bare_rows)


def test_curves_rows_follow_the_header_already_on_disk(tmp_path: Path) -> None:
    """A run resumed by a version with more columns appends under the old header."""
    path = tmp_path / "curves.csv"
    path.write_text("env_steps,coverage\n100,0.5\n")
    append_row(path, {"env_steps": 200, "coverage": 0.6, "shield_rate": 0.1})
    assert _rows(path) == [
        {"env_steps": "100", "coverage": "0.5"},
        {"env_steps": "200", "coverage": "0.6"},
    ]


def test_resume_continues_from_the_saved_state(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert cli.main(_args(out, steps=400, **{"eval.freq": 0})) == 0
    first = last_checkpoint(out)
    weights = torch.load(first / "training_state" / "state.pt", weights_only=False)
    saved_policy = load_start_policy(first / "pretrained_model", 0.2, False).policy.state_dict()
    saved_buffer = ReplayBuffer(4000, _space(), num_envs=4)
    saved_buffer.load(first / "training_state" / "replay_buffer.npz")

    # Everything the resumed run starts from equals what was saved.
    from uav_lerobot.rl import finetune as ft

    captured = {}
    original = ft.ckpt.load_training_state

    def spy(folder, updater, rng, buffer):
        counters, restored = original(folder, updater, rng, buffer)
        captured.update(
            counters=dict(counters),
            rng=rng.bit_generator.state,
            adam=copy.deepcopy(updater.critic_optimizer.state_dict()),
            policy={k: v.clone() for k, v in updater.policy.state_dict().items()},
            buffer_size=buffer.size,
            restored=restored,
        )
        return counters, restored

    # A run cut off after its last checkpoint had logged a row the resumed run logs again.
    with (out / "curves.csv").open("a") as f:
        f.write("500" + "," * (len(_rows(out / "curves.csv")[0]) - 1) + "\n")
    ft.ckpt.load_training_state = spy
    try:
        assert cli.main(["--resume=true", f"--output_dir={out}", "--steps=600"]) == 0
    finally:
        ft.ckpt.load_training_state = original
    assert captured["restored"] and captured["counters"]["env_steps"] == 400
    assert captured["counters"]["updates"] == weights["counters"]["updates"] == 51
    assert captured["rng"] == weights["numpy_rng"]
    for key, value in saved_policy.items():
        assert torch.equal(captured["policy"][key], value), key
    saved_adam = weights["optimizers"]["critic"]["state"]
    for index, state in captured["adam"]["state"].items():
        assert torch.equal(state["exp_avg"], saved_adam[index]["exp_avg"])
    assert captured["buffer_size"] == saved_buffer.size > 0
    # ...and the run went on from there: steps and updates continue, curves are appended
    # after the checkpoint's rows (the cut-off run's row at 500 is gone).
    rows = _rows(out / "curves.csv")
    assert [int(r["env_steps"]) for r in rows] == [200, 400, 600]
    assert int(rows[-1]["updates"]) == 101
    assert last_checkpoint(out).name == "000000600"


def _space():
    from uav_lerobot.envs.explore_env import ExploreEnv

    return ExploreEnv(scene=OPEN_ROOM, observations="O4").observation_space


def test_a_nan_loss_stops_the_run_and_keeps_the_last_good_checkpoint(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    from uav_lerobot.rl import finetune as ft
    from uav_lerobot.rl.sac import SACUpdater

    class PoisonedAfter(SACUpdater):
        """Feeds NaN rewards once the first checkpoint (400 env steps) exists."""

        def update(self, batch, update_actor=True):
            if (tmp_path / "run/checkpoints/000000400").exists():
                batch = {**batch, "reward": torch.full_like(batch["reward"], float("nan"))}
            return super().update(batch, update_actor)

    monkeypatch.setattr(ft, "SACUpdater", PoisonedAfter)
    assert cli.main(_args(tmp_path / "run", **{"eval.freq": 0})) == 3
    err = capsys.readouterr().err
    assert "critic loss is nan" in err and "last good checkpoint" in err
    last = last_checkpoint(tmp_path / "run")
    assert last.name == "000000400"
    policy = load_start_policy(last / "pretrained_model", 0.2, False).policy
    assert all(torch.isfinite(p).all() for p in policy.state_dict().values())


def test_bad_invocations_are_refused_with_a_reason(tmp_path: Path, capsys) -> None:
    assert cli.main(["--steps=10"]) == 2
    assert "--policy.path" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--observations=O9"]) == 2
    assert "O1, O2" in capsys.readouterr().err
    assert cli.main(["--resume=true", f"--output_dir={tmp_path}"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    assert (
        cli.main(
            [
                "--policy.path=/nonexistent/pretrained_model",
                f"--output_dir={tmp_path}",
                "--progress=false",
            ]
        )
        == 2
    )
    assert "not a directory" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--offline.bc_weight=1"]) == 2
    assert "--offline.bc_weight needs demonstrations" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--offline.bc_weight=-1"]) == 2
    assert "must be >= 0" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--offline.bc_decay_updates=-1"]) == 2
    assert "--offline.bc_decay_updates must be >= 0, got -1" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--shield.margin=-0.1"]) == 2
    assert "--shield.margin must be >= 0" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--shield.margin=0.1", "--shield.turn_steps=-1"]) == 2
    assert "--shield.turn_steps must be >= 0" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--shield.margin=0.1", "--shield.held_turn=1"]) == 2
    assert "--shield.held_turn must be in [0, 1)" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--env.shield_weight=-1"]) == 2
    assert "--env.shield_weight must be >= 0" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--env.frontier_shaping=-1"]) == 2
    assert "--env.frontier_shaping must be >= 0" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--env.scene=train_1,gen:hall:9-3"]) == 2
    assert "scene range 'gen:hall:9-3'" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--env.scene= , "]) == 2
    assert "--env.scene is empty" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--eval.scene=gen:101,nowhere"]) == 2
    assert "unknown scene 'nowhere'" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--eval.scene=tiny", "--eval.starts=9"]) == 2
    assert "'tiny' has 8 evaluation starts, fewer than --eval.starts=9" in capsys.readouterr().err
    assert cli.main(["--from-scratch=true", "--eval.starts=0"]) == 2
    assert "--eval.starts must be > 0" in capsys.readouterr().err
    # Without periodic evaluations its scenes and starts are not looked at.
    FinetuneConfig(from_scratch=True, eval=EvalSection(scene="nowhere", starts=0, freq=0))
    for flag in ("--shield.turn_steps=12", "--shield.held_turn=0.15", "--shield.turn_room=0.05"):
        assert cli.main(["--from-scratch=true", flag]) == 2
        assert "give --shield.margin too" in capsys.readouterr().err


@pytest.mark.slow
def test_sac_from_scratch_learns_to_cover_the_open_room(tmp_path: Path) -> None:
    """A real learning test: random flight covers ~36 % of the room before crashing; after
    4,000 env steps SAC must fly collision-free to >= 70 % coverage from fixed starts."""
    from uav_lerobot.envs.explore_env import ExploreEnv

    env = ExploreEnv(scene=OPEN_ROOM, observations="O4", time_limit_s=15.0)
    rng = np.random.default_rng(0)
    random_coverage = []
    for episode in range(16):
        env.reset(seed=episode)
        while True:
            *_, terminated, truncated, info = env.step(rng.uniform([0, -1], [1, 1]))
            if terminated or truncated:
                random_coverage.append(info["coverage"])
                break
    out = tmp_path / "learn"
    args = _args(
        out,
        steps=4000,
        prefill=500,
        updates_per_step=0.5,
        batch_size=64,
        buffer_size=20000,
        lr=1e-3,
        **{"eval.freq": 0, "eval.starts": 8},
    )
    assert cli.main(args) == 0
    bundle = load_start_policy(last_checkpoint(out) / "pretrained_model", 0.2, False)
    result = evaluate(bundle, OPEN_ROOM, starts=8, time_limit_s=15.0)
    assert np.mean(random_coverage) < 0.45
    assert result.coverage >= 0.70, result
    assert result.collision_rate <= 0.25, result


def test_frontier_shaping_changes_the_training_rewards_and_nothing_else(tmp_path: Path) -> None:
    """All steps random prefill (no updates): the same flights with and without the shaping;
    the training returns differ by its terms, the periodic evaluation's do not."""
    flags = {"steps": 480, "prefill": 480, "log_freq": 240, "save_freq": 480, "eval.freq": 480}
    runs = {}
    for weight in (0.0, 1.0):
        out = tmp_path / f"w{weight}"
        assert cli.main(_args(out, **flags, **{"env.frontier_shaping": weight})) == 0
        runs[weight] = (_rows(out / "curves.csv"), _rows(out / "evaluations.csv"))
    (bare, bare_evals), (shaped, shaped_evals) = runs[0.0], runs[1.0]
    assert [r["coverage"] for r in shaped] == [r["coverage"] for r in bare]
    assert [r["return"] for r in shaped] != [r["return"] for r in bare]
    assert shaped_evals == bare_evals
    saved = json.loads(
        (last_checkpoint(tmp_path / "w1.0") / "pretrained_model/train_config.json").read_text()
    )
    assert saved["env"]["frontier_shaping"] == 1.0


@pytest.fixture
def untrained_policy(tiny_sac_network: dict):
    """A fresh, seeded O4 uav_sac policy of the tiny network sizes."""
    torch.manual_seed(0)
    return new_policy("O4", 0.01, True, tiny_sac_network)


def test_the_periodic_evaluation_weights_the_shield_term_as_the_training_envs_do(
    untrained_policy,
) -> None:
    bundle = untrained_policy
    flights = {
        weight: evaluate(
            bundle,
            OPEN_ROOM,
            starts=2,
            time_limit_s=15.0,
            wrappers=(partial(ShieldWrapper, config=ShieldConfig(margin=0.1), penalty=weight),),
        )
        for weight in (0.0, 0.5, 2.0)
    }
    # The weight changes only the reward: the same flights, paid more the more it counts.
    assert len({(r.coverage, r.time_s) for r in flights.values()}) == 1
    assert flights[0.0].return_ > flights[0.5].return_ > flights[2.0].return_


def test_the_periodic_evaluation_flies_the_starts_uav_eval_flies(untrained_policy, monkeypatch):
    """``--eval.starts=N`` picks the same N evenly spread starts as ``uav-eval --starts=N``."""
    from uav_lerobot.evaluation.config import EvalConfig, plan_evaluation
    from uav_lerobot.rl import evaluate as periodic

    flown: list[tuple[str, int]] = []
    make_env = periodic.make_env

    def spy(kwargs, wrappers=()):
        flown.append((kwargs["scene"], kwargs["spawn"]))
        return make_env(kwargs, wrappers)

    monkeypatch.setattr(periodic, "make_env", spy)
    evaluate(untrained_policy, "tiny", starts=3, time_limit_s=1.0)
    plan = plan_evaluation(EvalConfig(scene="tiny", starts=3, output_dir="unused"))
    assert flown == [("tiny", i) for i in plan.starts["tiny"]] == [("tiny", i) for i in (0, 4, 7)]


def test_the_hull_reaches_the_training_and_the_evaluation_envs(untrained_policy, monkeypatch):
    from uav_lerobot.rl import evaluate as periodic
    from uav_lerobot.rl.finetune import _env_kwargs

    cfg = cli.parse_config([*_args(Path("unused")), "--env.hull=cylinder"])
    assert _env_kwargs(cfg, "O4")["drone"].hull == "cylinder"
    hulls: list[str] = []
    make_env = periodic.make_env

    def spy(kwargs, wrappers=()):
        hulls.append(kwargs["drone"].hull)
        return make_env(kwargs, wrappers)

    monkeypatch.setattr(periodic, "make_env", spy)
    evaluate(untrained_policy, "tiny", starts=1, time_limit_s=0.5, hull=cfg.env.hull)
    assert hulls == ["cylinder"]


def test_the_periodic_evaluation_averages_every_episode_of_several_scenes(
    untrained_policy, monkeypatch
) -> None:
    # One observation at a time: float results of a batched forward pass may differ in the
    # last bits with the batch's size, and a flight amplifies that; this test is about the
    # averaging, so each episode must fly the same whatever else is in the batch.
    def act_one_by_one(bundle, obs, stochastic, device="cpu"):
        rows = len(next(iter(obs.values())))
        one = [
            act(bundle, {k: v[i : i + 1] for k, v in obs.items()}, stochastic, device)
            for i in range(rows)
        ]
        return np.concatenate(one)

    monkeypatch.setattr(evaluate_module, "act", act_one_by_one)
    bundle = untrained_policy
    alone = {
        scene: evaluate(bundle, scene, starts=2, time_limit_s=10.0) for scene in (OPEN_ROOM, "tiny")
    }
    both = evaluate(bundle, f"{OPEN_ROOM}, tiny", starts=2, time_limit_s=10.0)
    assert both.episodes == 4 and all(r.episodes == 2 for r in alone.values())
    for field in ("coverage", "success_rate", "collision_rate", "time_s", "return_"):
        expected = np.mean([getattr(r, field) for r in alone.values()])
        assert getattr(both, field) == pytest.approx(expected), field
    with pytest.raises(ValueError, match="no evaluation scene"):
        evaluate(bundle, " , ", starts=2)


@pytest.mark.parametrize(
    ("scores", "best_step"),
    [
        # (success, collisions, coverage) of the evaluations at 400 and 800 env steps
        (((0.5, 0.5, 0.6), (0.5, 0.0, 0.5)), 800),  # equal successes: fewer collisions wins
        (((0.5, 0.0, 0.6), (0.0, 0.0, 0.9)), 400),  # successes come first
    ],
)
def test_the_best_periodic_evaluation_keeps_its_policy(
    scores, best_step: int, tmp_path: Path, monkeypatch, capsys
) -> None:
    from uav_lerobot.rl import finetune as ft
    from uav_lerobot.rl.evaluate import EvaluationResult

    results = iter(EvaluationResult(2, cov, ok, hit, 5.0, 1.0) for ok, hit, cov in scores)
    monkeypatch.setattr(ft, "evaluate", lambda *args, **kwargs: next(results))
    out = tmp_path / "run"
    assert cli.main(_args(out)) == 0
    best = out / "checkpoints" / "best"
    record = json.loads((best / "best.json").read_text())
    assert record["env_steps"] == best_step
    kept = (best / "pretrained_model" / "model.safetensors").read_bytes()
    same_step = out / "checkpoints" / f"{best_step:09d}" / "pretrained_model"
    assert kept == (same_step / "model.safetensors").read_bytes()
    assert f"best periodic evaluation at {best_step} env steps" in capsys.readouterr().out
    # A resumed run that goes on from before the best drops it with the later CSV rows.
    ckpt.drop_best_after(out, 399)
    assert not best.exists()


def test_the_bc_anchor_falls_linearly_to_zero_over_its_decay_and_stays_there() -> None:
    from uav_lerobot.rl.config import FinetuneConfig, OfflineSection

    held = FinetuneConfig(
        from_scratch=True, offline=OfflineSection(repo_id="local/x", bc_weight=2.0)
    )
    assert [held.bc_weight_at(u) for u in (0, 10**6)] == [2.0, 2.0]
    decaying = FinetuneConfig(
        from_scratch=True,
        offline=OfflineSection(repo_id="local/x", bc_weight=2.0, bc_decay_updates=100),
    )
    weights = [decaying.bc_weight_at(u) for u in (0, 25, 50, 100, 150)]
    assert weights == pytest.approx([2.0, 1.5, 1.0, 0.0, 0.0])
