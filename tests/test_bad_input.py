"""Bad input to every CLI: one line saying what is wrong, a failing exit status, no traceback,
and nothing left half-written. Each row calls the CLI's ``main(argv)`` in this process."""

from __future__ import annotations

import json
import socket
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import save_file

from uav_lerobot import demo
from uav_lerobot.data import hub_cli, record_cli
from uav_lerobot.evaluation import cli as eval_cli
from uav_lerobot.rl import cli as finetune_cli
from uav_lerobot.viz import cli as viz_cli


@dataclass(frozen=True)
class Case:
    """``main(argv)`` of one CLI: the message its error must contain, and the paths (under the
    test's folder) that must not exist afterwards."""

    cli: str
    argv: tuple[str, ...]
    message: str
    absent: tuple[str, ...] = ()


MAINS: dict[str, Callable[[list[str]], int | None]] = {
    "uav-eval": eval_cli.main,
    "uav-finetune": finetune_cli.main,
    "uav-record": record_cli.main,
    "uav-viz": viz_cli.main,
    "uav-hub": hub_cli.main,
    "uav-demo": demo.main,
}

# Placeholders in argv: {tmp} the test's folder, {corrupt} a checkpoint whose model.safetensors
# is cut in half, {garbage} one whose model.safetensors is not one, {busy} a port in use,
# {slim} a dataset without the image features.
REC = ("--scene=tiny", "--root={tmp}/ds", "--progress=false")
EVAL = ("--scene=tiny", "--output-dir={tmp}/out", "--progress=false")
TUNE = ("--from-scratch=true", "--output_dir={tmp}/out")
CASES = [
    # uav-eval
    Case("uav-eval", ("--starts=abc", *EVAL), "--starts: Couldn't parse 'abc' into an int"),
    Case("uav-eval", ("--shield=true", *EVAL), "--shield is a group of flags"),
    Case("uav-eval", ("--shield.margin=abc", *EVAL), "--shield.margin: Couldn't parse 'abc'"),
    Case("uav-eval", ("--shield.margin=-0.1", *EVAL), "--shield.margin must be >= 0"),
    Case("uav-eval", ("--shield.turn_steps=3", *EVAL), "give --shield.margin too"),
    Case(
        "uav-eval",
        ("--shield.margin=0.1", "--shield.held_turn=1", *EVAL),
        "--shield.held_turn must be in [0, 1)",
    ),
    Case("uav-eval", ("--policy=random", "--scene=test_Z"), "unknown scene 'test_Z'"),
    Case("uav-eval", ("--policy=random", "--scene=test_A,gen:3-1"), "scene range 'gen:3-1'"),
    Case("uav-eval", ("--policy=ppo", *EVAL), "unknown policy 'ppo'"),
    Case("uav-eval", ("--starts=9", *EVAL), "--starts must be between 1 and 8"),
    Case("uav-eval", ("--workers=0", *EVAL), "--workers must be >= 1", ("out",)),
    Case("uav-eval", ("--time-limit-s=0", *EVAL), "--time_limit_s must be > 0", ("out",)),
    Case("uav-eval", ("--controller=x", *EVAL), "--controller must be one of"),
    Case("uav-eval", ("--hull=sphere", *EVAL), "--hull must be one of box, cylinder, got"),
    Case("uav-eval", ("--observations=O9", *EVAL), "unknown observation set"),
    Case("uav-eval", ("--policy.path={tmp}/none", *EVAL), "is not a directory", ("out",)),
    Case(
        "uav-eval", ("--policy.path={corrupt}", *EVAL), "model.safetensors is truncated", ("out",)
    ),
    Case("uav-eval", ("--policy.path={garbage}", *EVAL), "is truncated or corrupt", ("out",)),
    Case("uav-eval", ("--scene=,", "--output-dir={tmp}/out"), "--scene is empty", ("out",)),
    Case("uav-eval", ("--nosuch=1", *EVAL), "unrecognized arguments: --nosuch=1"),
    Case("uav-eval", ("--resume=maybe", *EVAL), "--resume: Couldn't parse 'maybe' into a bool"),
    Case(
        "uav-eval",
        ("--continue-past-goal=maybe", *EVAL),
        "--continue_past_goal: Couldn't parse 'maybe' into a bool",
        ("out",),
    ),
    Case("uav-eval", ("--backend=spark", *EVAL), "--backend must be one of local, ray", ("out",)),
    Case("uav-eval", ("--ray.address=auto", *EVAL), "--ray.address needs --backend=ray", ("out",)),
    Case(
        "uav-eval",
        ("--backend=ray", "--ray.address=headnode", *EVAL),
        "--ray.address must be auto or HOST:PORT, got 'headnode'",
        ("out",),
    ),
    Case(
        "uav-eval",
        ("--backend=ray", "--ray.connect_timeout_s=0", *EVAL),
        "--ray.connect_timeout_s must be > 0",
        ("out",),
    ),
    # uav-finetune
    Case(
        "uav-finetune",
        ("--policy.path={corrupt}", "--output_dir={tmp}/out"),
        "model.safetensors is truncated",
        ("out",),
    ),
    Case("uav-finetune", ("--shield.margin=-1", *TUNE), "--shield.margin must be >= 0", ("out",)),
    Case("uav-finetune", ("--shield.turn_room=0.05", *TUNE), "give --shield.margin too"),
    Case("uav-finetune", ("--env.shield_weight=-1", *TUNE), "--env.shield_weight must be >= 0"),
    Case("uav-finetune", ("--env.hull=ball", *TUNE), "--env.hull must be one of box, cylinder"),
    Case("uav-finetune", ("--output_dir={tmp}/out",), "needs --policy.path", ("out",)),
    Case("uav-finetune", ("--steps=abc", *TUNE), "--steps: Couldn't parse 'abc' into an int"),
    Case(
        "uav-finetune",
        ("--eval.scene=tiny", "--eval.starts=9", *TUNE),
        "'tiny' has 8 evaluation starts, fewer than --eval.starts=9",
    ),
    # uav-record
    Case("uav-record", ("--spawn=99", *REC), "spawn 99: scene 'tiny' has evaluation starts 0..7"),
    Case("uav-record", ("--resume=maybe", *REC), "--resume: Couldn't parse 'maybe' into a bool"),
    Case("uav-record", ("--episodes=0", *REC), "--episodes must be >= 1, got 0", ("ds",)),
    Case("uav-record", ("--episodes=-2", *REC), "--episodes must be >= 1, got -2", ("ds",)),
    Case(
        "uav-record",
        ("--learner-path={corrupt}", *REC),
        "model.safetensors is truncated",
        ("ds",),
    ),
    Case("uav-record", ("--learner-path={tmp}/none", *REC), "is not a directory", ("ds",)),
    Case("uav-record", ("--expert=nobody", *REC), "unknown expert 'nobody'", ("ds",)),
    Case("uav-record", ("--scene=test_Z", "--root={tmp}/ds"), "unknown scene 'test_Z'", ("ds",)),
    Case("uav-record", ("--scene=gen:hall:9-3", *REC[1:]), "scene range 'gen:hall:9-3'", ("ds",)),
    Case(
        "uav-record",
        ("--scene=gen:atrium:3", *REC[1:]),
        "unknown floor family 'atrium' (families: narrow, hall, warren, corridor)",
        ("ds",),
    ),
    Case("uav-record", ("--beta=0.5", *REC), "--beta applies to DAgger only", ("ds",)),
    Case("uav-record", ("--shield.margin=-1", *REC), "--shield.margin must be >= 0", ("ds",)),
    Case("uav-record", ("--spawn=north", *REC), "spawn must be 'train' or a start index", ("ds",)),
    Case("uav-record", ("--time-limit-s=0", *REC), "time_limit_s must be > 0", ("ds",)),
    Case("uav-record", ("--backend=spark", *REC), "--backend must be one of local, ray", ("ds",)),
    Case("uav-record", ("--ray.address=auto", *REC), "--ray.address needs --backend=ray", ("ds",)),
    Case(
        "uav-record",
        ("--backend=ray", "--ray.address=headnode", *REC),
        "--ray.address must be auto or HOST:PORT, got 'headnode'",
        ("ds",),
    ),
    Case(
        "uav-record",
        ("--backend=ray", "--expert=keyboard", *REC),
        "--backend=ray flies scripted experts only",
        ("ds",),
    ),
    Case(
        "uav-record",
        ("--backend=ray", "--learner-path={tmp}", *REC),
        "--backend=ray does not fly a --learner-path yet",
        ("ds",),
    ),
    # uav-viz
    Case(
        "uav-viz",
        ("--repo-id=local/none", "--root={tmp}/none"),
        "no local dataset 'local/none'",
        ("none",),
    ),
    Case("uav-viz", ("--repo-id=local/never_recorded",), "no local dataset 'local/never_recorded'"),
    Case(
        "uav-viz",
        ("--repo-id=local/slim", "--root={slim}"),
        "has no observation.images.depth, observation.images.semantic, observation.occupancy",
    ),
    Case("uav-viz", ("--policy.path={corrupt}", "--save={tmp}/r.rrd"), "is truncated", ("r.rrd",)),
    Case("uav-viz", ("--repo-id=local/x", "--episode=x"), "--episode: Couldn't parse 'x'"),
    Case("uav-viz", ("--policy=random", "--shield.margin=-1"), "--shield.margin must be >= 0"),
    Case("uav-viz", ("--policy=random", "--viewer=tv"), "--viewer must be one of"),
    Case("uav-viz", (), "give either --repo-id (dataset playback) or --policy"),
    Case("uav-viz", ("--policy=random", "--grid_every=0"), "--grid_every must be >= 1"),
    Case("uav-viz", ("--policy=ppo", "--save={tmp}/r.rrd"), "unknown pilot 'ppo'", ("r.rrd",)),
    # uav-hub
    Case(
        "uav-hub",
        ("serve", "--port=notaport", "--data={tmp}/hub"),
        "--port: Couldn't parse 'notaport' into an int",
        ("hub",),
    ),
    Case(
        "uav-hub",
        ("serve", "--port={busy}", "--data={tmp}/hub"),
        "cannot serve on 127.0.0.1",
        ("hub",),
    ),
    Case(
        "uav-hub",
        ("serve", "--port=70000", "--data={tmp}/hub"),
        "port must be in 0..65535",
        ("hub",),
    ),
    Case("uav-hub", ("frobnicate",), "unknown command 'frobnicate'"),
    # uav-demo
    Case("uav-demo", ("--shield.margin=abc",), "--shield.margin: Couldn't parse 'abc'"),
    Case("uav-demo", ("--shield.held_turn=0.1",), "give --shield.margin too"),
]


def _checkpoint(folder: Path, weights: bytes) -> Path:
    """A ``pretrained_model/`` folder with a valid config and ``weights`` as its weights."""
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"type": "uav_bc", "observations": "O4"}))
    (folder / "model.safetensors").write_bytes(weights)
    return folder


@pytest.fixture(scope="module")
def placeholders(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """The shared inputs: broken checkpoints, a dataset without images, a port in use."""
    base = tmp_path_factory.mktemp("bad_input")
    save_file({"w": np.zeros(1000, np.float32)}, str(base / "good.safetensors"))
    good = (base / "good.safetensors").read_bytes()
    corrupt = _checkpoint(base / "corrupt/pretrained_model", good[: len(good) // 2])
    garbage = _checkpoint(base / "garbage/pretrained_model", b"not a safetensors file" * 4)
    slim = base / "slim"
    _slim_dataset(slim)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        yield {
            "corrupt": str(corrupt),
            "garbage": str(garbage),
            "slim": str(slim),
            "busy": str(busy.getsockname()[1]),
        }


def _slim_dataset(root: Path) -> None:
    """A one-episode LeRobot dataset with a pose, an action and a depth line but no images."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.pose": {"dtype": "float32", "shape": (4,), "names": None},
        "observation.depth_line": {"dtype": "float32", "shape": (64,), "names": None},
        "action": {"dtype": "float32", "shape": (2,), "names": None},
    }
    ds = LeRobotDataset.create("local/slim", fps=4, features=features, root=root)
    for _ in range(2):
        ds.add_frame(
            {
                "observation.pose": np.zeros(4, np.float32),
                "observation.depth_line": np.ones(64, np.float32),
                "action": np.zeros(2, np.float32),
                "task": "explore",
            }
        )
    ds.save_episode()
    ds.finalize()


def _run(main: Callable[[list[str]], int | None], argv: list[str]) -> tuple[int, str]:
    """``main(argv)``'s exit status and what it printed to stderr, as the interpreter would
    report a ``SystemExit`` (a text code is printed and exits 1)."""
    try:
        status = main(argv)
    except SystemExit as done:
        if isinstance(done.code, str):
            return 1, done.code
        status = done.code
    return (0 if status is None else int(status)), ""


def test_the_table_covers_every_cli_that_flies_a_policy_and_then_some() -> None:
    assert len(CASES) >= 40
    assert {c.cli for c in CASES} == set(MAINS)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c.cli} {' '.join(c.argv)}"[:80])
def test_bad_input_is_one_line_and_a_failing_status(
    case: Case,
    placeholders: dict[str, str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    values = {**placeholders, "tmp": str(tmp_path)}
    argv = [a.format(**values) for a in case.argv]
    status, exit_text = _run(MAINS[case.cli], argv)
    err = capsys.readouterr().err + exit_text
    assert status != 0, err
    assert case.message in err, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    usage = [line for line in lines if not line.startswith("usage:") and line[:1] != " "]
    assert len(usage if "unrecognized" in case.message else lines) == 1, err
    for name in case.absent:
        assert not (tmp_path / name).exists(), f"{name} was written"
