"""``uav-finetune``: SAC fine-tuning of a ``uav_bc`` checkpoint (or SAC from scratch).

``uav-finetune --policy.path=DIR`` or ``--from_scratch=true``; ``--resume=true --output_dir=D``
continues run ``D`` from its last checkpoint with the configuration it saved (flags given
again on the command line override it, e.g. a larger ``--steps``).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from uav_lerobot import cli_args
from uav_lerobot.cli_args import underscore_flags
from uav_lerobot.rl.config import FinetuneConfig
from uav_lerobot.rl.layout import BEST, PRETRAINED, TRAIN_CONFIG, last_checkpoint
from uav_lerobot.rl.openmp import configure_openmp_wait

PROG = "uav-finetune"


def parse_config(argv: Sequence[str]) -> FinetuneConfig:
    """The run's configuration: the flags, on top of the saved one when resuming."""
    args = underscore_flags(argv)
    resume = any(a in ("--resume=true", "--resume=True", "--resume") for a in args)
    if resume and "--help" not in args and "-h" not in args:
        out_flags = [a for a in args if a.startswith("--output_dir=")]
        if not out_flags:
            raise ValueError("--resume=true needs --output_dir=DIR (the run to continue)")
        saved = last_checkpoint(Path(out_flags[-1].split("=", 1)[1])) / PRETRAINED / TRAIN_CONFIG
        return cli_args.parse_config(FinetuneConfig, args, prog=PROG, config_path=saved)
    return cli_args.parse_config(FinetuneConfig, args, prog=PROG)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uav-finetune``; returns the exit status."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    try:
        cfg = parse_config(sys.argv[1:] if argv is None else argv)
        if cfg.policy.path:  # a bad checkpoint fails before the output folder is made
            from uav_lerobot.evaluation.checkpoint import read_checkpoint_config, verify_weights

            read_checkpoint_config(cfg.policy.path)
            verify_weights(cfg.policy.path)
    except (ValueError, FileNotFoundError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    except SystemExit as done:  # a bad flag (reported) or --help
        return int(done.code or 0)
    # Idle OpenMP threads spin briefly, then sleep (rl/openmp.py). Set before torch loads;
    # torch and LeRobot load only for a real run.
    configure_openmp_wait()
    from uav_lerobot.rl.finetune import finetune
    from uav_lerobot.rl.sac import NonFiniteLossError

    try:
        result = finetune(cfg)
    except NonFiniteLossError as err:
        try:
            kept = f"the last good checkpoint is {last_checkpoint(cfg.output_path)}"
        except FileNotFoundError:
            kept = "no checkpoint had been written yet"
        print(f"{PROG}: error: {err}; {kept}", file=sys.stderr)
        return 3
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"{PROG}: interrupted; resume with --resume=true --output_dir={cfg.output_dir}",
            file=sys.stderr,
        )
        return 130
    print(
        f"{PROG}: {result.env_steps} env steps, {result.updates} updates; policy in "
        f"{result.last_checkpoint / PRETRAINED}; curves in {result.output_dir / 'curves.csv'}"
    )
    if result.best is not None:
        b = result.best
        print(
            f"{PROG}: best periodic evaluation at {b['env_steps']} env steps (success "
            f"{b['success_rate']:.0%}, collisions {b['collision_rate']:.0%}, coverage "
            f"{b['coverage']:.1%}): {result.output_dir / 'checkpoints' / BEST / PRETRAINED}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
