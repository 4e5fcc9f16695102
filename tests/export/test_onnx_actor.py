"""``uav-export``: the ONNX actor matches the torch policy, documents its inputs, and refuses
what it cannot fly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot
from uav_lerobot.export import cli
from uav_lerobot.export.onnx_actor import ExportError, OnnxActor, export_onnx, random_flight


@pytest.mark.parametrize(
    ("observations", "network"),
    [
        ("O4", {}),
        ("O6", {}),
        ("O7", {}),
        ("O8", {}),
        ("O4", {"map_pool": 1}),
        ("O7", {"clearance_sectors": 16}),
        ("O4", {"encoder": "convnext_gap", "map_pool": 1, "flat_features": 0}),
    ],
)
def test_the_onnx_actor_flies_the_torch_policys_actions(
    observations: str, network: dict, tmp_path: Path, make_bc_checkpoint
) -> None:
    checkpoint = make_bc_checkpoint(observations, tmp_path / "bc", **network)
    assert cli.main([f"--policy.path={checkpoint}", f"--out={tmp_path / 'p.onnx'}"]) == 0
    actor = OnnxActor(tmp_path / "p.onnx")
    pilot = load_checkpoint_pilot(checkpoint)
    frames = random_flight(observations, 200, seed=4)
    batch = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    expected = np.stack([pilot.act(None, f) for f in frames])
    assert np.abs(actor.act_batch(batch) - expected).max() <= 1e-4
    assert np.abs(actor.act(frames[7]) - expected[7]).max() <= 1e-4


def test_the_file_documents_its_inputs_and_output(tmp_path: Path, make_bc_checkpoint) -> None:
    import onnx

    out = export_onnx(make_bc_checkpoint("O6", tmp_path / "bc"), tmp_path / "p.onnx")
    model = onnx.load(str(out))
    meta = json.loads({p.key: p.value for p in model.metadata_props}["uav_lerobot"])
    assert meta["policy_type"] == "uav_bc" and meta["observations"] == "O6"
    inputs = {i["name"]: i for i in meta["inputs"]}
    assert [i.name for i in model.graph.input] == [i["name"] for i in meta["inputs"]]
    assert inputs["occupancy"] == {
        **inputs["occupancy"],
        "shape": ["batch", 64, 64],
        "dtype": "uint8",
        "range": "class ids 0..3",
    }
    assert inputs["depth_line"]["dtype"] == "float32" and inputs["depth_line"]["range"] == "0..4"
    assert set(inputs) == {
        "occupancy",
        "depth_line",
        "semantic_line",
        "linear_velocity",
        "angular_velocity",
    }
    assert meta["output"]["shape"] == ["batch", 2]


def test_bad_exports_and_files_are_refused_in_one_line(
    tmp_path: Path, make_bc_checkpoint, capsys
) -> None:
    other = tmp_path / "act"
    other.mkdir()
    (other / "config.json").write_text(json.dumps({"type": "act"}))
    assert cli.main([f"--policy.path={other}", f"--out={tmp_path / 'x.onnx'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert "policy type 'act'" in err and "\n" not in err and not (tmp_path / "x.onnx").exists()
    assert cli.main([f"--policy.path={tmp_path / 'missing'}", "--out=x.onnx"]) == 2
    assert "is not a directory" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:
        cli.main([f"--policy.path={other}", "--out=policy.txt"])
    assert usage.value.code == 2 and "must end in .onnx" in capsys.readouterr().err

    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not a model")
    with pytest.raises(ExportError, match="is not an ONNX model"):
        OnnxActor(garbage)
    actor = OnnxActor(export_onnx(make_bc_checkpoint("O4", tmp_path / "bc"), tmp_path / "p.onnx"))
    actor.check_observations("O4")
    with pytest.raises(ExportError, match="exported for observations=O4, not O6"):
        actor.check_observations("O6")
    with pytest.raises(ExportError, match="needs 'semantic_line'"):
        actor.act({"occupancy": np.zeros((64, 64), np.uint8), "depth_line": np.ones(64, "f4")})


def test_uav_eval_flies_the_onnx_file_as_it_flies_the_checkpoint(
    tmp_path: Path, make_bc_checkpoint
) -> None:
    import csv

    from uav_lerobot.evaluation.cli import main as uav_eval

    checkpoint = make_bc_checkpoint("O4", tmp_path / "bc")
    onnx_file = export_onnx(checkpoint, tmp_path / "bc_policy.onnx")
    out = tmp_path / "eval"
    args = [
        f"--policy.path={checkpoint}",
        f"--policy.onnx={onnx_file}",
        "--label=torch",
        "--scene=tiny",
        "--starts=3",
        "--time-limit-s=30",
        "--workers=1",
        "--progress=false",
        f"--output-dir={out}",
    ]
    assert uav_eval(args) == 0
    with (out / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    by_policy: dict[str, list[float]] = {}
    for row in rows:
        by_policy.setdefault(row["policy"], []).append(float(row["coverage"]))
    assert set(by_policy) == {"torch", "bc_policy.onnx"}
    assert len(by_policy["torch"]) == 3
    for torch_cov, onnx_cov in zip(by_policy["torch"], by_policy["bc_policy.onnx"], strict=True):
        assert abs(torch_cov - onnx_cov) <= 0.1  # coverage in %: the same flights


def test_a_uav_sac_checkpoint_exports_its_actor(tmp_path: Path) -> None:
    import torch

    from uav_lerobot.rl.policy import new_policy

    torch.manual_seed(2)
    bundle = new_policy("O4", 0.2, critic_layer_norm=False, network={})
    for part in (bundle.policy, bundle.preprocessor, bundle.postprocessor):
        part.save_pretrained(tmp_path / "sac")
    actor = OnnxActor(export_onnx(tmp_path / "sac", tmp_path / "sac.onnx"))
    assert actor.metadata["policy_type"] == "uav_sac"
    pilot = load_checkpoint_pilot(tmp_path / "sac")
    frames = random_flight("O4", 50, seed=9)
    batch = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    expected = np.stack([pilot.act(None, f) for f in frames])
    assert np.abs(actor.act_batch(batch) - expected).max() <= 1e-4
