"""``uav-scenes``: list the scene catalog and render floor plans.

    uav-scenes list [--split=test] [--scene=gen:hall:1-5,gen:warren:7]
    uav-scenes render --scene=test_A --out=map.png [--px-per-m=40] [--starts=false]

Each subcommand's flags come from a draccus dataclass (``uav-scenes <command> --help``);
``--px-per-m`` and ``--px_per_m`` are both accepted. Exit code 2 for usage errors (unknown
subcommand, unknown scene, invalid scene file).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_lerobot.cli_args import parse_config
from uav_lerobot.scenes.catalog import list_scenes, load_scene, scene_info, scene_list
from uav_lerobot.scenes.render import floor_plan_image, write_png

PROG = "uav-scenes"


@dataclass
class ListConfig:
    """Print a table of the catalog scenes (name, split, spaces, doors, area, starts)."""

    # Only list scenes of this split (train, test, dev or generated); all when empty.
    split: str = ""
    # List these scenes instead of the catalog: a comma list of any scene names, where
    # gen:[<family>:]<first>-<last> names a range of procedural floors.
    scene: str = ""


@dataclass
class RenderConfig:
    """Render a scene's floor plan top-down to a PNG image."""

    # Scene: a catalog name (train_1..3, test_A..C, tiny), gen:<seed>, gen:<family>:<seed>
    # (families narrow, hall, warren, corridor) or a path to a .yaml file.
    scene: str = "test_A"
    # Output PNG path.
    out: Path = Path("map.png")
    # Image resolution in pixels per metre.
    px_per_m: float = 40.0
    # Draw the evaluation starts (arrows labelled with their position index).
    starts: bool = True


def run_list(cfg: ListConfig) -> int:
    """Print the catalog table; return the exit code."""
    names = scene_list(cfg.scene)
    infos = [scene_info(n) for n in names] if names else list_scenes()
    rows = [s for s in infos if not cfg.split or s.split == cfg.split]
    if not rows:
        print(f"{PROG} list: no scenes of split '{cfg.split}'", file=sys.stderr)
        return 2
    width = max(9, *(len(s.name) for s in rows))
    split_width = max(6, *(len(s.split) for s in rows))
    print(
        f"{'name':<{width}} {'split':<{split_width}} {'spaces':>6} {'doors':>5} {'area m2':>8} "
        f"{'starts':>6}  description"
    )
    for s in rows:
        print(
            f"{s.name:<{width}} {s.split:<{split_width}} {s.n_spaces:>6} {s.n_doors:>5} "
            f"{s.floor_area_m2:>8.1f} {s.n_evaluation_starts:>6}  {s.description}"
        )
    return 0


def run_render(cfg: RenderConfig) -> int:
    """Render ``cfg.scene`` to ``cfg.out``; return the exit code."""
    plan = load_scene(cfg.scene)
    img, _ = floor_plan_image(plan, px_per_m=cfg.px_per_m, starts=cfg.starts)
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    write_png(img, str(cfg.out))
    print(f"wrote {cfg.out} ({img.shape[1]} x {img.shape[0]} px, scene {plan.name})")
    return 0


COMMANDS: dict[str, tuple[type, Callable[[Any], int]]] = {
    "list": (ListConfig, run_list),
    "render": (RenderConfig, run_render),
}


def _usage() -> str:
    return (
        f"usage: {PROG} {{{','.join(COMMANDS)}}} [flags]\n\n"
        "  list    print the scene catalog (training, test and dev scenes) or --scene's\n"
        "  render  draw a floor plan to a PNG (--scene, --out, --px-per-m, --starts)\n\n"
        f"Run '{PROG} <command> --help' for a command's flags."
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uav-scenes``; returns (and, run as a script, exits with) the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print(_usage(), file=sys.stderr)
        return 2
    if args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    command, rest = args[0], args[1:]
    if command not in COMMANDS:
        print(f"{PROG}: unknown command '{command}'\n\n{_usage()}", file=sys.stderr)
        return 2
    config_class, run = COMMANDS[command]
    cfg = parse_config(config_class, rest, prog=f"{PROG} {command}")
    try:
        return run(cfg)
    except ValueError as exc:  # unknown scene names and invalid floor-plan files
        print(f"{PROG} {command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
