"""The reproduction's report from evaluation results: tables and the orderings against the
thesis's, on results.json files written here (the slow quick reproduction runs the real CLIs)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from lab.report import THESIS, write_report


def _write_eval(path: Path, coverage: Mapping[str, float]) -> None:
    """A one-policy ``uav-eval`` results.json with ``coverage[scene]`` as its mean coverage."""
    summary = {"coverage_std": 1.0, "time_mean": 900.0, "time_std": 10.0}
    summary |= {"collision_rate": 20.0, "success_rate": 0.0}
    results = {scene: {"coverage_mean": c, **summary} for scene, c in coverage.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"scenes": list(coverage), "results": {"uav_bc:last": results}}))


def _thesis_mean(table: str, setting: str) -> float:
    rows = [r for r in THESIS[table] if r["setting"] == setting]
    return sum(r["coverage"][0] for r in rows) / len(rows)


def test_the_report_orders_the_settings_by_coverage_next_to_the_thesis(tmp_path: Path) -> None:
    # Ablation, ours on test_A..C: O3 > O1 > O2 > O4 (means 40, 30, 20, 10).
    for obs, c in {"O1": 30.0, "O2": 20.0, "O3": 40.0, "O4": 10.0}.items():
        scenes = {"test_A": c - 2, "test_B": c, "test_C": c + 2}
        _write_eval(tmp_path / f"bc/{obs}_n20/eval/results.json", scenes)
    # Trajectories: coverage falls with the number of trajectories (the 20-run is O4's).
    for count, c in {5: 50.0, 10: 45.0}.items():
        scenes = {"test_A": c, "test_B": c, "test_C": c}
        _write_eval(tmp_path / f"bc/O4_n{count:02d}/eval/results.json", scenes)

    report = write_report(
        tmp_path, ["O1", "O2", "O3", "O4"], 20, [5, 10, 20], tmp_path / "bc/O4_n30"
    ).read_text()

    thesis = {o: _thesis_mean("ablation", o) for o in ("O1", "O2", "O3", "O4")}
    assert thesis["O4"] > thesis["O1"] > thesis["O2"] > thesis["O3"]  # the thesis's Table 7.1-7.3
    ablation = report[report.index("## Ablation") : report.index("## Trajectories")]
    assert "| O3 | test_B | 40.0 ± 1.0 | 900 ± 10 | 20.0 | 0.0 |" in ablation
    assert "ours O3 > O1 > O2 > O4; the thesis's O4 > O1 > O2 > O3." in ablation
    # Ranks 1..4 against 4, 2, 3, 1: sum d^2 = 9 + 0 + 0 + 9, rho = 1 - 6 * 18 / 60.
    assert "Spearman's rho between the two: -0.80 (4 settings)." in ablation

    trajectories = report[report.index("## Trajectories") :]
    thesis_by_count = [_thesis_mean("trajectories", n) for n in ("5", "10", "20")]
    assert thesis_by_count[1] < thesis_by_count[0] < thesis_by_count[2]
    assert "ours 5 > 10 > 20; the thesis's 20 > 5 > 10." in trajectories
    assert "between the two: -0.50 (3 settings)" in trajectories
    assert "of coverage with the number: ours -1.00, the thesis's 0.50." in trajectories
    assert (tmp_path / "report/ablation_coverage.png").stat().st_size > 5_000


def test_no_ordering_without_three_settings_on_the_thesis_scenes(tmp_path: Path) -> None:
    for obs in ("O1", "O2", "O3"):
        _write_eval(tmp_path / f"bc/{obs}_n02/eval/results.json", {"tiny": 10.0})
    _write_eval(tmp_path / "bc/O4_n02/eval/results.json", {"test_A": 10.0})
    _write_eval(tmp_path / "bc/O4_n01/eval/results.json", {"test_A": 12.0})

    report = write_report(
        tmp_path, ["O1", "O2", "O3", "O4"], 2, [1, 2], tmp_path / "bc/O4_n02"
    ).read_text()

    assert "| O1 | tiny | 10.0 ± 1.0 |" in report
    assert "Ordered by mean coverage" not in report


def _write_headline_eval(path: Path, success: Mapping[str, float]) -> None:
    """A ``uav-eval`` results.json of the headline's policies (labels) on test_A..C, each with
    ``success[label]`` as its success rate on every floor and overall."""
    summary = {"coverage_mean": 70.0, "coverage_std": 1.0, "time_mean": 900.0, "time_std": 10.0}
    summary |= {"collision_rate": 10.0}
    scenes = ["test_A", "test_B", "test_C"]
    results = {
        label: {scene: {**summary, "success_rate": rate} for scene in scenes}
        for label, rate in success.items()
    }
    overall = {label: {**summary, "success_rate": rate} for label, rate in success.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"scenes": scenes, "results": results, "overall": overall}))


def test_the_headline_section_says_whether_the_thesis_ordering_holds(tmp_path: Path) -> None:
    eval_json = tmp_path / "headline/eval/results.json"
    _write_headline_eval(eval_json, {"frontier": 90.0, "bc": 5.0, "sac": 40.0, "bc_sac": 80.0})
    _write_headline_eval(tmp_path / "headline/eval_past_goal/results.json", {"bc_sac": 0.0})
    report = write_report(tmp_path, [], 20, [], tmp_path / "bc/O4_n30").read_text()
    headline = report[report.index("## Headline: BC, SAC") :]
    thesis = next(r for r in THESIS["rl"] if r["setting"] == "BC + SAC, continuous")
    row = f"| BC+SAC | test_{thesis['scene']} | 70.0 ± 1.0 | 900 ± 10 | 10.0 | 80.0 | "
    assert row + f"{thesis['coverage'][0]:.1f}" in headline
    assert "| frontier expert | test_A |" in headline and "| BC | test_C |" in headline
    assert (
        "Success over every test start: BC+SAC (80.0 %) > SAC (40.0 %) > BC (5.0 %). "
        "The thesis's ordering BC+SAC > SAC > BC is reproduced." in headline
    )
    assert "going on past 80 %" in headline and "--stages=headline" in headline

    _write_headline_eval(eval_json, {"bc": 5.0, "sac": 80.0, "bc_sac": 40.0})
    report = write_report(tmp_path, [], 20, [], tmp_path / "bc/O4_n30").read_text()
    assert "SAC (80.0 %) > BC+SAC (40.0 %) > BC (5.0 %)" in report
    assert "BC+SAC > SAC > BC is not reproduced." in report
