"""``uav-export``: write a ``uav_bc`` / ``uav_sac`` checkpoint's deterministic actor as ONNX.

Example::

    uav-export --policy.path=models/bc_sac --out=policy.onnx
    uav-eval --policy.onnx=policy.onnx --scene=test_A

See ``docs/export.md``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

from uav_lerobot.cli_args import parse_config

PROG = "uav-export"


@dataclass
class ExportPolicySection:
    """The checkpoint to export."""

    # A uav_bc or uav_sac pretrained_model/ folder.
    path: str | None = None


@dataclass
class ExportConfig:
    """Write the deterministic actor of a uav_bc / uav_sac checkpoint to one ONNX file: inputs
    are the env's observation arrays (class maps as uint8 ids, depth line in metres,
    velocities), the preprocessing is inside the graph, the output is the action (forward,
    yaw_rate); the file's metadata lists every input's name, shape, dtype and range. Example:
    uav-export --policy.path=models/bc_sac --out=policy.onnx
    """

    policy: ExportPolicySection = field(default_factory=ExportPolicySection)
    # The ONNX file to write (its folder is created).
    out: str = "policy.onnx"
    # ONNX opset of the graph.
    opset: int = 17

    def __post_init__(self) -> None:
        if not self.policy.path:
            raise ValueError("uav-export needs --policy.path=DIR (a pretrained_model/ folder)")
        if not self.out.endswith(".onnx"):
            raise ValueError(f"--out={self.out!r}: the file name must end in .onnx")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uav-export``; returns the exit status."""
    # A bad flag ends the program here: one error line, exit status 2 (cli_args.parse_config).
    cfg = parse_config(ExportConfig, sys.argv[1:] if argv is None else argv, prog=PROG)
    from uav_lerobot.export.onnx_actor import export_onnx

    try:
        out = export_onnx(cfg.policy.path, cfg.out, cfg.opset)
    except (ValueError, FileNotFoundError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    print(f"{PROG}: wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
