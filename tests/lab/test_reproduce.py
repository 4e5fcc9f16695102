"""scripts/reproduce.py: trajectory subsets, and (slow) every stage end to end, then cached."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from lab import jobs, reproduce
from lab.jobs import Job
from lab.reproduce import PRESETS, ReproduceConfig, Reproduction, main
from lab.shield_sweep import (
    GRID_FLAGS,
    VALIDATION_SCENES,
    ShieldSetting,
    read_best,
    shield_grid,
)
from uav_lerobot.data.provenance import write_sidecar
from uav_lerobot.evaluation.journal import JOURNAL


@pytest.fixture
def commands(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    """Every CLI the reproduction would run, recorded (not run) by a stand-in for
    ``lab.jobs.run_command``; a shield sweep chooses the last setting of its grid, writing its
    ``best.json`` and a run folder as the real one does."""
    recorded: list[list[str]] = []

    def fake(job: Job) -> None:
        args = list(job.cmd)
        recorded.append(args)
        if len(args) > 1 and Path(args[1]).name == "sweep_shield.py":
            flags = dict(a.removeprefix("--").split("=", 1) for a in args[2:])
            chosen = shield_grid(*(flags[k] for k in GRID_FLAGS))[-1]
            out = Path(flags["output_dir"])
            (out / chosen.label).mkdir(parents=True, exist_ok=True)
            (out / chosen.label / "results.json").write_text("{}")
            (out / "best.json").write_text(json.dumps({"setting": asdict(chosen)}))

    monkeypatch.setattr(jobs, "run_command", fake)
    return recorded


def test_trajectory_subsets_go_round_robin_over_scenes_and_keep_augmented_copies(
    tmp_path: Path,
) -> None:
    repro = Reproduction(ReproduceConfig(output_dir=tmp_path, preset="quick"))
    scenes = ["train_1"] * 3 + ["train_2"] * 2 + ["train_3"] * 2
    write_sidecar(repro.expert_root, {i: {"scene": s} for i, s in enumerate(scenes)})
    # The augmented set: each source episode, then its mirror image, in source order.
    augmented = {}
    for i in range(len(scenes)):
        augmented[2 * i] = {"source_episode": i, "augmentation": "none"}
        augmented[2 * i + 1] = {"source_episode": i, "augmentation": "flip"}
    write_sidecar(repro.augmented_root, augmented)
    # Round robin: train_1 #0, train_2 #3, train_3 #5, train_1 #1, ...
    assert repro.trajectory_subset(3) == [0, 1, 6, 7, 10, 11]
    assert repro.trajectory_subset(4) == [0, 1, 2, 3, 6, 7, 10, 11]
    assert len(repro.trajectory_subset(7)) == 14
    with pytest.raises(ValueError, match="recorded 7"):
        repro.trajectory_subset(8)


def test_the_laptop_preset_is_the_full_protocol_on_fewer_starts_and_rl_steps() -> None:
    full, laptop = PRESETS["full"], PRESETS["laptop"]
    assert replace(full, eval_starts=10, rl_steps=100_000) == laptop
    assert laptop.shielded.rl_steps == 300_000  # the shielded recipe keeps its 300k env steps
    assert ReproduceConfig(preset="laptop").preset == "laptop"


def test_a_bc_run_cut_off_resumes_from_its_last_checkpoint_or_starts_again(
    tmp_path: Path, commands: list[list[str]]
) -> None:
    repro = Reproduction(ReproduceConfig(output_dir=tmp_path, preset="quick"))
    out = tmp_path / "bc_run"
    last = out / "train/checkpoints/last/pretrained_model"
    (out / "train").mkdir(parents=True)  # cut off before its first checkpoint
    assert repro.lerobot_train(out, ["--policy.loss=l2"], steps=40, saves=4) == last
    fresh = commands.pop()
    assert not (out / "train").exists()  # lerobot-train refuses an existing output dir
    assert "--policy.loss=l2" in fresh and "--save_freq=10" in fresh and fresh[-1] == "--steps=40"
    assert (out / ".trained").exists()

    (out / ".trained").unlink()  # cut off after a checkpoint
    last.mkdir(parents=True)
    repro.lerobot_train(out, ["--policy.loss=l2"], steps=40, saves=4)
    assert commands.pop()[1:] == [
        f"--config_path={last / 'train_config.json'}",
        "--resume=true",
        "--steps=40",
    ]
    repro.lerobot_train(out, ["--policy.loss=l2"], steps=40, saves=4)
    assert commands == []  # finished: cached


def test_an_evaluation_cut_off_goes_on_from_its_journal(
    tmp_path: Path, commands: list[list[str]]
) -> None:
    repro = Reproduction(ReproduceConfig(output_dir=tmp_path, preset="quick"))
    out = tmp_path / "rl/eval"
    repro.evaluate(out, ["--policy=frontier"])
    assert "--resume=true" not in commands.pop()  # a first run starts afresh
    (out / ".evaluated").unlink()
    (out / JOURNAL).write_bytes(b"")  # cut off: the journal of its finished episodes is there
    repro.evaluate(out, ["--policy=frontier"])
    assert commands.pop()[-2:] == ["--resume=true", f"--output_dir={out}"]
    repro.evaluate(out, ["--policy=frontier"])
    assert commands == []  # finished: cached


def test_the_shielded_stage_on_the_full_preset_runs_the_readmes_best_evaluation(
    tmp_path: Path, commands: list[list[str]]
) -> None:
    Reproduction(ReproduceConfig(output_dir=tmp_path, preset="full")).shielded()
    evals = {
        Path(c[-1].removeprefix("--output_dir=")).name: c[1:]
        for c in commands
        if Path(c[0]).name == "uav-eval"
    }
    bc_sac = tmp_path / "shielded/bc_sac/run/checkpoints/last/pretrained_model"
    best = evals["eval_bc_sac_turn_room"]
    shield = ["--shield.margin=0.1", "--shield.turn_steps=12"]
    shield += ["--shield.held_turn=0.15", "--shield.turn_room=0.0"]
    assert best[: 1 + len(shield)] == [f"--policy.path={bc_sac}", *shield]
    assert "--scene=test_A,test_B,test_C" in best and "--time_limit_s=1500.0" in best
    assert not any(flag.startswith("--starts") for flag in best)  # every start: 60 per scene
    bc = tmp_path / "shielded/bc/train/checkpoints/last/pretrained_model"
    assert evals["eval_bc_turn_room"][: 1 + len(shield)] == [f"--policy.path={bc}", *shield]
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert "reproduce.py --preset=full --stages=shielded" in readme
    # The best evaluation runs first, right after the training it needs.
    tools = [Path(c[0]).name for c in commands]
    first_eval = tools.index("uav-eval")
    assert tools[first_eval - 1] == "uav-finetune" and list(evals)[:2] == [
        "eval_bc_sac_turn_room",
        "eval_bc_turn_room",
    ]


def test_the_shielded_stage_chooses_its_shield_on_validation_floors_for_the_test_floors(
    tmp_path: Path, commands: list[list[str]]
) -> None:
    Reproduction(ReproduceConfig(output_dir=tmp_path, preset="full")).shielded()
    sweeps = [c for c in commands if Path(c[1]).name == "sweep_shield.py"]
    bc_sac = tmp_path / "shielded/bc_sac/run/checkpoints/last/pretrained_model"
    common = [
        f"--policy_path={bc_sac}",
        f"--scenes={','.join(VALIDATION_SCENES)}",  # never the test floors
        "--starts=5",
        "--margins=0.1",
        "--time_limit_s=1500.0",
        "--workers=2",
    ]
    first = tmp_path / "shielded/shield_sweep/held_room"
    second = tmp_path / "shielded/shield_sweep/turn_steps"
    assert sweeps == [
        [
            sweeps[0][0],
            str(reproduce.SWEEP_SCRIPT),
            *common,
            "--turn_steps=12",
            "--held_turns=0,0.15,0.3",
            "--turn_rooms=off,0,0.05",
            f"--output_dir={first}",
        ],
        [  # the first round's winner (here its last setting) at each number of turn steps
            sweeps[1][0],
            str(reproduce.SWEEP_SCRIPT),
            *common,
            "--turn_steps=0,6,12,24",
            "--held_turns=0.3",
            "--turn_rooms=0.05",
            f"--output_dir={second}",
        ],
    ]
    # The first round's winner is in the second round's grid: copied, not flown again.
    assert (second / "m0.1_turn12_held0.3_room0.05/results.json").is_file()
    evals = {Path(c[-1]).name.removeprefix("--output_dir="): c[1:] for c in commands}
    chosen = ShieldSetting(0.1, 24, 0.3, 0.05).eval_flags()
    bc = tmp_path / "shielded/bc/train/checkpoints/last/pretrained_model"
    for name, policy in (("eval_bc_sac_validated", bc_sac), ("eval_bc_validated", bc)):
        assert evals[name][: 1 + len(chosen)] == [f"--policy.path={policy}", *chosen]
        assert "--scene=test_A,test_B,test_C" in evals[name]
    order = [Path(c[-1].removeprefix("--output_dir=")).name for c in commands]
    assert (
        order.index("turn_steps")
        < order.index("eval_bc_sac_validated")
        < order.index("eval_bc_validated")
    )


def test_the_headline_stage_flies_each_runs_validation_best_with_no_shield(
    tmp_path: Path, commands: list[list[str]], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "headline"
    bc = out / "bc/train/checkpoints/last/pretrained_model"
    sac = out / "sac/run/checkpoints/best/pretrained_model"
    bc_sac = out / "bc_sac/run/checkpoints/best/pretrained_model"
    record = jobs.run_command

    def train(job: Job) -> None:  # recorded, not run: leave the model the tool would leave
        record(job)
        if job.tool in ("lerobot-train", "uav-finetune"):
            for model in (bc, sac, bc_sac):
                model.mkdir(parents=True, exist_ok=True)
                (model / "config.json").write_text(str(model))

    monkeypatch.setattr(jobs, "run_command", train)
    Reproduction(ReproduceConfig(output_dir=tmp_path, preset="full")).headline()
    by_tool: dict[str, list[list[str]]] = {}
    for c in commands:
        by_tool.setdefault(Path(c[0]).name, []).append(c[1:])
    recipe = reproduce.REPO / "datasets/smooth_expert.yaml"
    assert by_tool["uav-record"] == [[f"--recipe={recipe}", *by_tool["uav-record"][0][1:]]]
    assert "--flip=true" in by_tool["uav-augment"][0]
    assert not any("noise" in flag for flag in by_tool["uav-augment"][0])
    (bc_train,) = by_tool["lerobot-train"]
    assert {"--policy.observations=O7", "--policy.clearance_sectors=16", "--steps=4000"} <= set(
        bc_train
    )
    assert not set(reproduce.THESIS_NETWORK) & set(bc_train)  # uav_bc's default network
    assert f"--dataset.root={out / 'data/smooth_lines'}" in bc_train
    finetunes = {
        Path(c[-1].removeprefix("--output_dir=")).parent.name: c for c in by_tool["uav-finetune"]
    }
    both = {
        "--steps=400000",
        "--n_step=3",
        "--policy.critic_layer_norm=true",
        "--updates_per_step=0.25",
        f"--eval.scene={','.join(VALIDATION_SCENES)}",  # checkpoints chosen off the test floors
        f"--env.scene=train_1,train_2,train_3,{reproduce.TRAINING_FAMILIES}",
    }
    assert both <= set(finetunes["bc_sac"]) and both <= set(finetunes["sac"])
    assert not any("save_buffer" in f for f in finetunes["bc_sac"] + finetunes["sac"])
    assert {
        f"--policy.path={bc.parents[3] / 'train/checkpoints/last/pretrained_model'}",
        "--offline.bc_decay_updates=50000",
        "--lr=0.0001",
    } <= set(finetunes["bc_sac"])
    assert {"--from_scratch=true", "--observations=O7", "--policy.clearance_sectors=16"} <= set(
        finetunes["sac"]
    )
    evals = {Path(c[-1].removeprefix("--output_dir=")).name: c for c in by_tool["uav-eval"]}
    flown = [f"--policy.path={bc}", "--label=bc", f"--policy.path={sac}", "--label=sac"]
    flown += [f"--policy.path={bc_sac}", "--label=bc_sac"]
    assert evals["eval"][:7] == ["--policy=frontier,smooth", *flown]
    assert evals["eval_past_goal"][:8] == [*evals["eval"][:7], "--continue_past_goal=true"]
    for flags in evals.values():
        assert "--scene=test_A,test_B,test_C" in flags and "--time_limit_s=1500.0" in flags
        assert not any(flag.startswith("--shield") for flag in flags)
    for label, model in (("bc", bc), ("sac", sac), ("bc_sac", bc_sac)):
        assert (out / "models" / label / "config.json").read_text() == str(model)


@pytest.mark.parametrize("seed", [None, 7])
def test_a_training_seed_reaches_every_training_run_and_only_those(
    tmp_path: Path, commands: list[list[str]], seed: int | None
) -> None:
    config = ReproduceConfig(output_dir=tmp_path, preset="quick", training_seed=seed)
    Reproduction(config).shielded()
    seeded = {Path(c[0]).name for c in commands if any(a.startswith("--seed=") for a in c)}
    trainers = [c for c in commands if Path(c[0]).name in ("lerobot-train", "uav-finetune")]
    assert len(trainers) == 3  # BC, BC + SAC, SAC from scratch
    if seed is None:
        assert seeded == set()  # the tools' defaults: the published runs
    else:
        assert seeded == {"lerobot-train", "uav-finetune"}
        assert all(f"--seed={seed}" in c for c in trainers)


def test_a_recipe_file_is_found_when_run_from_outside_the_checkout(
    tmp_path: Path, commands: list[list[str]], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    repro = Reproduction(ReproduceConfig(output_dir=tmp_path / "out", preset="laptop"))
    repro.record_and_augment(repro.preset.shielded.recipe, tmp_path / "d/w", tmp_path / "d/a")
    recipe = Path(commands[0][1].removeprefix("--recipe="))
    assert recipe == reproduce.REPO / "datasets/thesis_window.yaml" and recipe.is_file()


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="preset"):
        ReproduceConfig(preset="huge")
    with pytest.raises(ValueError, match="unknown stage"):
        ReproduceConfig(stages="data,fly")
    assert ReproduceConfig(stages="report,data").stage_list == ["data", "report"]


def test_a_stopped_stage_still_adds_its_time_and_a_resumed_one_sums_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    argv = ["--preset=quick", "--stages=data", f"--output_dir={out}"]

    def stopped(self: Reproduction) -> None:
        time.sleep(0.2)
        raise KeyboardInterrupt

    monkeypatch.setattr(Reproduction, "data", stopped)
    with pytest.raises(KeyboardInterrupt):
        main(argv)
    first = json.loads((out / "stage_times.json").read_text())["data"]
    assert first >= 0.2
    monkeypatch.setattr(Reproduction, "data", lambda self: time.sleep(0.1))
    assert main(argv) == 0
    second = json.loads((out / "stage_times.json").read_text())["data"]
    assert second >= first + 0.05  # the sum of both, each rounded to 0.1 s


def test_sigterm_stops_the_running_cli_and_records_the_stage_time(tmp_path: Path) -> None:
    out = tmp_path / "stopped"
    proc = subprocess.Popen(
        [sys.executable, str(reproduce.REPO / "scripts/reproduce.py"), "--preset=quick"]
        + ["--stages=data", f"--output_dir={out}"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    for line in proc.stdout:  # the first CLI (uav-record) has started
        if line.startswith("$ "):
            break
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    rest = proc.communicate(timeout=60)[0]
    assert proc.returncode == 128 + signal.SIGTERM
    assert "== stage data:" in rest and "not finished" in rest
    assert json.loads((out / "stage_times.json").read_text())["data"] >= 1.0
    still_running = [
        c for c in Path("/proc").glob("[0-9]*/cmdline") if str(out) in _read_cmdline(c)
    ]
    assert not still_running, "the CLI the stage ran outlived reproduce.py"


def _read_cmdline(path: Path) -> str:
    try:
        return path.read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:  # the process ended while we looked
        return ""


@pytest.mark.slow
@pytest.mark.timeout(1800)  # ~11 min beside two trainings: every stage's real CLIs
def test_quick_reproduction_runs_every_stage_then_skips_them(tmp_path: Path, capsys) -> None:
    out = tmp_path / "repro"
    assert main(["--preset=quick", f"--output_dir={out}", "--workers=1"]) == 0
    first = capsys.readouterr().out
    assert first.count("$ ") >= 10  # every CLI printed before it ran
    times = json.loads((out / "stage_times.json").read_text())
    assert list(times) == [
        "data",
        "ablation",
        "trajectories",
        "rl",
        "shielded",
        "headline",
        "report",
    ]
    report = (out / "report" / "report.md").read_text()
    headings = ("## Ablation", "## Trajectories", "## RL", "## Shielded", "## Stage wall times")
    for heading in headings:
        assert heading in report
    assert "python scripts/reproduce.py --preset=quick --stages=data,ablation" in report
    assert "Preset `quick`; evaluation starts per test scene: 1." in report
    for row in (
        "| O1 | tiny |",
        "| O4 | tiny |",
        "| 1 | tiny |",
        "| 2 | tiny |",
        "| frontier | tiny |",
        "| BC | tiny |",
        "| SAC | tiny |",
        "| BC+SAC | tiny |",
    ):
        assert row in report, row
    shielded = report[report.index("## Shielded") :]
    assert "`python scripts/reproduce.py --preset=quick --stages=shielded`" in shielded
    rows = ("| BC (window pilot, L2) | tiny |", "| SAC | tiny |", "| BC+SAC | tiny |")
    turning = ("| BC, turning shield | tiny |", "| BC+SAC, turning shield | tiny |")
    turning += tuple(f"| {p}, turning + held-turn shield | tiny |" for p in ("BC", "BC+SAC"))
    turning += tuple(
        f"| {p}, turning + held-turn + turn-room shield | tiny |" for p in ("BC", "BC+SAC")
    )
    validated = tuple(f"| {p}, validation-chosen shield | tiny |" for p in ("BC", "BC+SAC"))
    for row in (*rows, "| BC+SAC, sampled actions | tiny |", *turning, *validated):
        assert row in shielded, row
    chosen = read_best(out / "shielded/shield_sweep/turn_steps")
    assert f"The validation-chosen shield is `{chosen.label}`" in shielded
    assert "`shielded/shield_sweep/held_room/sweep.md`" in shielded
    pngs = ("ablation", "trajectories", "rl", "shielded")
    for png in pngs:
        assert (out / "report" / f"{png}_coverage.png").stat().st_size > 5_000
    for curves in ("rl", "shielded"):
        assert (out / curves / "learning_curves.png").stat().st_size > 10_000
    _check_shielded_recipe(out / "shielded")
    headline = report[report.index("## Headline") :]
    for policy in ("BC+SAC", "SAC", "BC", "frontier expert", "smooth-turn expert"):
        assert f"| {policy} | tiny |" in headline, policy
    assert "## Headline: coverage in the time limit, episodes going on past 80 %" in headline
    assert "The thesis's ordering BC+SAC > SAC > BC is" in headline
    for label in ("bc", "sac", "bc_sac"):  # what models/ holds: no optimizer or training state
        names = {p.name for p in (out / "headline/models" / label).iterdir()}
        assert {"config.json", "model.safetensors", "policy_preprocessor.json"} <= names
    # The ablation's O4 run at 2 trajectories is the trajectory study's n=2 run: trained once.
    assert sorted(p.name for p in (out / "bc").iterdir()) == ["O1_n02", "O4_n01", "O4_n02"]

    assert main(["--preset=quick", f"--output_dir={out}", "--workers=1"]) == 0
    assert "$ " not in capsys.readouterr().out  # everything cached: no CLI ran again


def _check_shielded_recipe(out: Path) -> None:
    """The shielded stage ran the recipe it says: successful window-pilot flights without the
    full images, L2 BC on them, SAC through the shield with them mixed in, shielded evals."""
    recorded = json.loads((out / "data/window/meta/info.json").read_text())
    demos = json.loads((out / "data/window_O4/meta/info.json").read_text())
    assert "observation.images.depth" in recorded["features"]
    assert not {"observation.images.depth", "observation.images.semantic"} & set(demos["features"])
    assert demos["total_episodes"] >= 2  # at least one successful flight and its mirror image
    bc = json.loads((out / "bc/train/checkpoints/last/pretrained_model/config.json").read_text())
    assert (bc["loss"], bc["optimizer_lr"]) == ("l2", 1e-3)
    sac = json.loads(
        (out / "bc_sac/run/checkpoints/last/pretrained_model/train_config.json").read_text()
    )
    assert (sac["shield"]["margin"], sac["offline"]["repo_id"]) == (0.1, "local/window_O4")
    assert sac["offline"]["bc_weight"] == 10.0
    curves = (out / "bc_sac/run/curves.csv").read_text().splitlines()
    assert "shield_rate" in curves[0].split(",") and len(curves) > 1
    scratch = json.loads(
        (out / "sac/run/checkpoints/last/pretrained_model/train_config.json").read_text()
    )
    assert scratch["from_scratch"] and scratch["shield"]["margin"] == 0.1
    assert scratch["offline"]["repo_id"] is None and scratch["steps"] == sac["steps"]
    evals = ("eval_bc", "eval_bc_sac", "eval_sac", "eval_bc_sac_sampled")
    turning = ("eval_bc_turn", "eval_bc_sac_turn", "eval_bc_turn_held", "eval_bc_sac_turn_held")
    room = ("eval_bc_turn_room", "eval_bc_sac_turn_room")
    for name in (*evals, *turning, *room):
        config = json.loads((out / name / "results.json").read_text())["config"]
        shield = config["shield"]
        assert shield["margin"] == 0.1
        assert config["sample_actions"] == name.endswith("sampled")
        assert shield["turn_steps"] == (12 if name in turning + room else 0)
        held = name.endswith("held") or name in room
        assert shield["held_turn"] == (0.15 if held else 0.0)
        assert shield["turn_room"] == (0.0 if name in room else None)
    # Round one: held turn 0.15 with and without the room rule at 12 steps; round two: its
    # winner at 0 and 12 steps, the 12-step run copied from round one; then the test floors
    # through round two's choice.
    first, second = out / "shield_sweep/held_room", out / "shield_sweep/turn_steps"
    winner = read_best(first)
    assert winner.turn_steps == 12 and winner.held_turn == 0.15
    assert len((first / "sweep.csv").read_text().splitlines()) == 3
    assert len((second / "sweep.csv").read_text().splitlines()) == 3
    assert (second / winner.label / "results.json").read_bytes() == (
        first / winner.label / "results.json"
    ).read_bytes()
    chosen = read_best(second)
    assert (chosen.held_turn, chosen.turn_room) == (winner.held_turn, winner.turn_room)
    for name in ("eval_bc_validated", "eval_bc_sac_validated"):
        config = json.loads((out / name / "results.json").read_text())["config"]
        assert chosen.matches(config) and config["scene"] == "tiny"
