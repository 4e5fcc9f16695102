"""Loading LeRobot checkpoints as pilots: error paths, observation conversion, and the full load
path on a minimal test plugin (type ``uav_evaltest``, registered here, not a real policy)."""

import json
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation import checkpoint
from uav_lerobot.evaluation.checkpoint import (
    CheckpointError,
    checkpoint_observations,
    checkpoint_summary,
    default_label,
    load_checkpoint_pilot,
    observation_batch,
    read_checkpoint_config,
)
from uav_lerobot.evaluation.policies import resolve_policies


def _config_dir(tmp_path: Path, config: object, name: str = "pretrained_model") -> Path:
    path = tmp_path / "run" / name
    path.mkdir(parents=True)
    (path / "config.json").write_text(config if isinstance(config, str) else json.dumps(config))
    return path


def test_missing_folder_and_config_are_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="is not a directory"):
        read_checkpoint_config(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="config.json not found"):
        read_checkpoint_config(tmp_path)


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ("{not json", "is not valid JSON"),
        ({"input_features": {}}, "has no 'type' field"),
        ({"type": "act"}, "policy type 'act' is not supported by uav-eval"),
    ],
)
def test_bad_configs_are_reported(tmp_path, config, message):
    with pytest.raises(CheckpointError, match=message):
        read_checkpoint_config(_config_dir(tmp_path, config))


def test_unsupported_type_fails_before_loading_anything(tmp_path):
    path = _config_dir(tmp_path, {"type": "diffusion"})
    with pytest.raises(CheckpointError, match="supported: uav_bc, uav_sac"):
        load_checkpoint_pilot(path)
    with pytest.raises(CheckpointError, match="not supported"):
        resolve_policies([], [str(path)])


def test_an_unregistered_type_is_reported_with_the_plugin_hint(tmp_path, monkeypatch, capsys):
    from uav_lerobot.evaluation.cli import main

    monkeypatch.setattr(checkpoint, "SUPPORTED_POLICY_TYPES", ("uav_unregistered",))
    path = _config_dir(tmp_path, {"type": "uav_unregistered", "observations": "O4"})
    with pytest.raises(CheckpointError, match="lerobot_policy_uav plugin installed"):
        load_checkpoint_pilot(path)
    args = ["--scenes=tiny", "--starts=1", "--workers=1", "--progress=false"]
    assert main([f"--policy.path={path}", *args, f"--output-dir={tmp_path / 'out'}"]) == 2
    assert "cannot load the policy" in capsys.readouterr().err


def test_observations_come_from_the_config_or_its_input_features():
    assert checkpoint_observations({"observations": "O2"}) == (
        "occupancy",
        "depth_line",
        "linear_velocity",
        "angular_velocity",
    )
    features = {"observation.occupancy": {}, "observation.depth_line": {}, "action": {}}
    assert checkpoint_observations({"input_features": features}) == ("occupancy", "depth_line")
    with pytest.raises(CheckpointError, match="cannot tell the checkpoint's observations"):
        checkpoint_observations({"input_features": {"observation.state": {}}})
    with pytest.raises(CheckpointError, match="cannot tell"):
        checkpoint_observations({})


def test_checkpoint_specs_are_labelled_by_what_they_are_or_by_label(tmp_path):
    path = _config_dir(tmp_path, {"type": "uav_bc", "observations": "O4"})
    assert checkpoint_summary(path) == ("uav_bc", ("occupancy", "depth_line", "semantic_line"))
    specs = resolve_policies(["random"], [str(path), str(path)])
    assert [s.name for s in specs] == ["random", "bc", "bc#2"]
    assert specs[1].kind == "checkpoint" and specs[1].path == str(path)
    named = resolve_policies([], [str(path), str(path)], labels=["start"])
    assert [s.name for s in named] == ["start", "bc"]
    with pytest.raises(ValueError, match="--label gives 2 names for 1"):
        resolve_policies([], [str(path)], labels=["a", "b"])


def test_a_sac_checkpoint_is_named_by_the_run_that_wrote_it(tmp_path):
    """``uav-finetune``'s train_config.json beside a uav_sac says how it started: from scratch
    (sac), from a uav_bc checkpoint (bc_sac), or from another uav_sac (that one's name)."""
    bc = _config_dir(tmp_path / "bc", {"type": "uav_bc", "observations": "O4"})

    def sac(name: str, run: dict | None) -> Path:
        path = _config_dir(tmp_path / name, {"type": "uav_sac", "observations": "O4"})
        if run is not None:
            (path / "train_config.json").write_text(json.dumps(run))
        return path

    scratch = sac("scratch", {"from_scratch": True, "policy": {"path": None}})
    tuned = sac("tuned", {"from_scratch": False, "policy": {"path": str(bc)}})
    again = sac("again", {"from_scratch": False, "policy": {"path": str(tuned)}})
    gone = sac("gone", {"from_scratch": False, "policy": {"path": str(tmp_path / "nowhere")}})
    bare = sac("bare", None)
    labels = [default_label(p) for p in (bc, scratch, tuned, again, gone, bare)]
    assert labels == ["bc", "sac", "bc_sac", "bc_sac", "bc_sac", "sac"]
    specs = resolve_policies([], [str(scratch), str(tuned)], sample_actions=True)
    assert [s.name for s in specs] == ["sac+sampled", "bc_sac+sampled"]


def test_observation_batch_adds_a_batch_dim_and_reshapes():
    obs = {
        "depth": np.ones((48, 64), np.float32),
        "occupancy": np.full((64, 64), 2, np.uint8),
        "depth_line": np.arange(64, dtype=np.float32),
    }
    shapes = {"observation.depth": (1, 48, 64), "observation.occupancy": (64, 64)}
    batch = observation_batch(obs, shapes)
    assert set(batch) == set(shapes)
    assert tuple(batch["observation.depth"].shape) == (1, 1, 48, 64)
    occupancy = batch["observation.occupancy"]
    assert tuple(occupancy.shape) == (1, 64, 64) and str(occupancy.dtype) == "torch.float32"
    assert float(occupancy.max()) == 2.0
    with pytest.raises(CheckpointError, match="observation.semantic_line"):
        observation_batch(obs, {"observation.semantic_line": (64,)})
    with pytest.raises(CheckpointError, match="does not fit"):
        observation_batch(obs, {"observation.depth_line": (65,)})


@pytest.fixture
def evaltest_checkpoint(tmp_path, monkeypatch) -> Path:
    """A saved ``uav_evaltest`` checkpoint (weights, config, processors), its type allowed."""
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    from fake_uav_policy.configuration_uav_evaltest import UavEvaltestConfig
    from fake_uav_policy.modeling_uav_evaltest import UavEvaltestPolicy
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import make_pre_post_processors

    config = UavEvaltestConfig(
        device="cpu",
        push_to_hub=False,
        observations="O1",
        input_features={
            "observation.depth_line": PolicyFeature(FeatureType.STATE, (64,)),
            "observation.occupancy": PolicyFeature(FeatureType.STATE, (4096,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
    )
    path = tmp_path / "evaltest" / "pretrained_model"
    UavEvaltestPolicy(config).save_pretrained(path)
    for pipeline in make_pre_post_processors(config):
        pipeline.save_pretrained(path)
    monkeypatch.setattr(
        checkpoint, "SUPPORTED_POLICY_TYPES", (*checkpoint.SUPPORTED_POLICY_TYPES, "uav_evaltest")
    )
    return path


def test_a_saved_checkpoint_flies_through_its_processors(evaltest_checkpoint):
    import torch

    assert checkpoint_summary(evaltest_checkpoint) == ("uav_evaltest", ("occupancy", "depth_line"))
    pilot = load_checkpoint_pilot(evaltest_checkpoint)
    assert pilot.input_shapes == {"observation.depth_line": (64,), "observation.occupancy": (4096,)}
    env = ExploreEnv(scene="tiny", observations="O1", spawn=0)
    obs, _ = env.reset(seed=0)
    pilot.reset(env)
    assert pilot.policy.resets == 1
    for _ in range(5):
        action = pilot.act(env, obs)
        line = torch.from_numpy(obs["depth_line"])[None]
        with torch.no_grad():
            z = pilot.policy.linear(line)[0]
        expected = [torch.sigmoid(z[0]).item(), torch.tanh(z[1]).item()]
        assert action.dtype == np.float32 and action.shape == (2,)
        assert action == pytest.approx(expected, abs=1e-6)
        obs, *_ = env.step(action)


def test_uav_eval_runs_a_checkpoint_policy(evaltest_checkpoint, tmp_path):
    from uav_lerobot.evaluation.cli import main

    out = tmp_path / "eval"
    args = ["--scenes=tiny", "--starts=2", "--time-limit-s=10", "--workers=1", "--progress=false"]
    assert main([f"--policy.path={evaltest_checkpoint}", *args, f"--output-dir={out}"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert list(results["results"]) == ["evaltest"]
    assert results["policies"][0]["observations"] == ["occupancy", "depth_line"]
    assert (out / "visitation" / "evaltest__tiny.png").is_file()


def test_a_checkpoint_flies_on_one_torch_thread_and_the_caller_keeps_its_own(
    evaltest_checkpoint, tmp_path, monkeypatch
):
    import torch

    from uav_lerobot.evaluation import runner
    from uav_lerobot.evaluation.cli import main

    seen: list[int] = []
    run = runner.EpisodeWorker.run

    def counting_run(self, job):
        seen.append(torch.get_num_threads())
        return run(self, job)

    monkeypatch.setattr(runner.EpisodeWorker, "run", counting_run)
    caller = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        args = ["--scenes=tiny", "--starts=2", "--time-limit-s=5", "--workers=1"]
        args += ["--progress=false", f"--output-dir={tmp_path / 'eval'}"]
        assert main([f"--policy.path={evaltest_checkpoint}", *args]) == 0
        assert seen == [1, 1]  # in this process, one thread per episode step
        assert torch.get_num_threads() == 2  # and given back afterwards
    finally:
        torch.set_num_threads(caller)


def test_sampled_actions_are_seeded_per_episode_and_labelled(tmp_path, tiny_sac_network):
    import torch

    from uav_lerobot.evaluation.cli import main
    from uav_lerobot.rl.policy import new_policy

    torch.manual_seed(0)
    bundle = new_policy("O4", 0.2, True, tiny_sac_network)
    model = tmp_path / "sac_run" / "pretrained_model"
    for part in (bundle.policy, bundle.preprocessor, bundle.postprocessor):
        part.save_pretrained(model)
    args = [f"--policy.path={model}", "--scenes=tiny", "--starts=2", "--time-limit-s=10"]
    args += ["--workers=1", "--progress=false"]

    def flights(name: str, *extra: str) -> dict:
        assert main([*args, *extra, f"--output-dir={tmp_path / name}"]) == 0
        results = json.loads((tmp_path / name / "results.json").read_text())
        return {
            label: [(e["coverage"], e["return"]) for e in results["episodes"]]
            for label in results["results"]
        }

    deterministic = flights("mean")
    sampled = flights("sampled", "--sample-actions=true")
    assert list(deterministic) == ["sac"]
    assert list(sampled) == ["sac+sampled"]
    assert sampled["sac+sampled"] != deterministic["sac"]
    assert list(flights("named", "--label=mine")) == ["mine"]
    assert flights("again", "--sample-actions=true") == sampled  # the same draws per episode


def test_seeds_labelled_name_at_tag_are_reported_each_and_pooled(tmp_path, tiny_sac_network):
    import torch

    from uav_lerobot.evaluation.cli import main
    from uav_lerobot.evaluation.metrics import summarize
    from uav_lerobot.evaluation.report import read_episodes_csv
    from uav_lerobot.rl.policy import new_policy

    models = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        bundle = new_policy("O4", 0.2, True, tiny_sac_network)
        models.append(tmp_path / f"sac_{seed}" / "pretrained_model")
        for part in (bundle.policy, bundle.preprocessor, bundle.postprocessor):
            part.save_pretrained(models[-1])
    args = [f"--policy.path={m}" for m in models]
    args += ["--scenes=tiny", "--starts=2", "--time-limit-s=10", "--workers=1", "--progress=false"]
    out = tmp_path / "eval"
    assert main([*args, "--label=sac@seed0,sac@seed1", f"--output-dir={out}"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert list(results["results"]) == ["sac@seed0", "sac@seed1", "sac"]
    assert results["seed_pools"] == {"sac": ["sac@seed0", "sac@seed1"]}
    episodes = read_episodes_csv(out / "episodes.csv")
    assert results["overall"]["sac"] == summarize(episodes).to_dict()
    assert results["overall"]["sac"]["n_episodes"] == 4
    assert "| sac (pooled, 2 seeds) | tiny |" in (out / "results.md").read_text()

    clash = tmp_path / "clash"
    assert main([*args, "--label=sac@seed0,sac", f"--output-dir={clash}"]) == 2
    assert not clash.exists()
