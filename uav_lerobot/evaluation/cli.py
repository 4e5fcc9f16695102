"""``uav-eval``: evaluate baselines and LeRobot checkpoints on the test floors.

Examples::

    uav-eval --policy=frontier,random                       # 3 test scenes x 60 starts each
    uav-eval --policy.path=outputs/bc/pretrained_model --policy.path=outputs/sac/pretrained_model
    uav-eval --policy=random --scene=tiny --starts=2 --time-limit-s=30 --workers=1

Flags are draccus ones (``--a.b=v``); dashes and underscores are interchangeable in flag names,
``--policy=X`` is short for ``--policy.name=X``, and ``--policy.name`` / ``--policy.path`` may be
repeated (their values are joined).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from uav_lerobot.cli_args import parse_config
from uav_lerobot.data.recorder import RecorderError
from uav_lerobot.evaluation.checkpoint import CheckpointError
from uav_lerobot.evaluation.config import EvalConfig, plan_evaluation
from uav_lerobot.evaluation.journal import JournalError
from uav_lerobot.evaluation.pipeline import evaluate, open_executor, write_outputs
from uav_lerobot.evaluation.report import RESULTS_MD
from uav_lerobot.ray_cluster import RayBackendError, cluster_address

_JOINED = ("policy.name", "policy.path", "policy.onnx", "label")
#: What ``--help`` says of the section flags.
SECTIONS = {
    "policy": (
        "built-in baselines, short for --policy.name (frontier, window_frontier, smooth, random)"
    ),
}
#: Exit status after Ctrl-C (partial results are still written).
EXIT_INTERRUPTED = 130


def normalize_argv(argv: Sequence[str]) -> list[str]:
    """Rewrite ``uav-eval`` arguments into draccus's: ``--a-b`` -> ``--a_b``, ``--policy=X`` ->
    ``--policy.name=X``, ``--scenes`` -> ``--scene``, and repeated ``--policy.name`` /
    ``--policy.path`` joined with commas."""
    out: list[str] = []
    joined: dict[str, list[str]] = {k: [] for k in _JOINED}
    args = list(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        i += 1
        if not arg.startswith("--") or arg == "--help":
            out.append(arg)
            continue
        name, eq, value = arg[2:].partition("=")
        if not eq and i < len(args) and not args[i].startswith("--"):
            value, eq = args[i], "="
            i += 1
        name = name.replace("-", "_")
        if name == "policy":
            name = "policy.name"
        if name == "scenes":
            name = "scene"
        if name in joined and eq:
            joined[name].append(value)
        else:
            out.append(f"--{name}{eq}{value}")
    out += [f"--{k}={','.join(v)}" for k, v in joined.items() if v]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the flags, run the evaluation, write the outputs; print the thesis-style table."""
    args = normalize_argv(sys.argv[1:] if argv is None else argv)
    try:
        cfg = parse_config(EvalConfig, args, prog="uav-eval", sections=SECTIONS)
    except SystemExit as done:  # a bad flag (reported) or --help
        return int(done.code or 0)
    try:
        plan = plan_evaluation(cfg)
    except (ValueError, FileNotFoundError) as e:
        print(f"uav-eval: error: {e}", file=sys.stderr)
        return 2
    names = ", ".join(p.name for p in plan.policies)
    where = f"{cfg.workers} worker(s)"
    if cfg.backend == "ray":
        where = f"Ray ({cluster_address(cfg.ray) or f'this machine, {cfg.workers} CPUs'})"
    try:
        with open_executor(cfg) as executor:
            print(
                f"uav-eval: {len(plan.jobs)} episodes ({names} on {', '.join(plan.scenes)}) on "
                f"{where} -> {plan.output_dir}",
                file=sys.stderr,
            )
            result = evaluate(plan, executor)
    except (RecorderError, CheckpointError, JournalError, RayBackendError) as e:
        print(f"uav-eval: error: {e}", file=sys.stderr)
        return 2
    write_outputs(result)
    print((plan.output_dir / RESULTS_MD).read_text())
    if not result.complete:
        print(
            f"uav-eval: interrupted after {len(result.records)} of {len(plan.jobs)} episodes; "
            f"partial results in {plan.output_dir}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    return 0


if __name__ == "__main__":
    sys.exit(main())
