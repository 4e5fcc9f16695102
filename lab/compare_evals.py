"""Compare two ``uav-eval`` runs start for start and print the tables as markdown.

Usage::

    python lab/compare_evals.py BASE OTHER
    python lab/compare_evals.py bc_seed0,bc_seed1 bc_sac_seed0,bc_sac_seed1  # pooled seeds

``BASE`` and ``OTHER`` are ``uav-eval`` output folders (or their ``episodes.csv``), comma-separated
to pool several runs per side; the i-th run of one side is paired with the i-th of the other.
Folders joined with ``+`` are parts of one run (its floors evaluated by separate calls).
Prints each side's success (Wilson 95 % interval), per-scene success and coverage, AUC,
collisions and median time of a success, then OTHER minus BASE: successes gained and lost per
scene, starts failed by both, and the mean per-start differences of ``--metrics`` with their
95 % intervals. See ``lab/paired.py``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from lab.paired import (
    DEFAULT_METRICS,
    compare_paired,
    load_run,
    markdown_comparison,
    pair_runs,
    summarize_side,
)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Command-line flags."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("base", help="uav-eval output folder(s), comma-separated to pool")
    parser.add_argument("other", help="the runs to compare with BASE, paired one to one")
    parser.add_argument("--base-label", default="base", help="name of BASE in the tables")
    parser.add_argument("--other-label", default="other", help="name of OTHER in the tables")
    parser.add_argument(
        "--metrics",
        default=",".join(DEFAULT_METRICS),
        help="per-start metrics to difference: coverage, auc, time_s, return, success, "
        "coverage_at_<t>s",
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Load, pair, compare and print; exit 2 with a message on bad input."""
    args = parse_args(argv)
    try:
        base = [load_run(p) for p in args.base.split(",")]
        other = [load_run(p) for p in args.other.split(",")]
        pairs = pair_runs(base, other)
        paired = compare_paired(pairs, [m for m in args.metrics.split(",") if m])
    except ValueError as e:
        print(f"compare_evals: {e}", file=sys.stderr)
        return 2
    print(
        markdown_comparison(
            summarize_side(args.base_label, base), summarize_side(args.other_label, other), paired
        ),
        end="",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
