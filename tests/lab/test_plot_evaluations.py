"""lab/plot_evaluations.py: pooling counts episodes, the table and figure, one-line errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

from lab.plot_evaluations import main, pool, read_evaluations

HEADER = "env_steps,episodes,coverage,success_rate,collision_rate,time_s,return\n"


def _write(path: Path, rows: list[tuple[int, int, float, float, float]]) -> Path:
    path.mkdir(parents=True)
    lines = [f"{s},{n},{cov},{succ},{coll},100.0,5.0\n" for s, n, cov, succ, coll in rows]
    (path / "evaluations.csv").write_text(HEADER + "".join(lines))
    return path


def test_pooling_counts_the_episodes_of_the_rows_in_range(tmp_path: Path) -> None:
    run = _write(
        tmp_path / "a",
        [(50000, 24, 0.5, 0.25, 0.5), (100000, 24, 0.7, 0.5, 0.25), (150000, 8, 0.9, 1.0, 0.0)],
    )
    rows = read_evaluations(run)
    p = pool(rows, 100000, 150000)
    assert (p.episodes, p.successes, p.collisions) == (32, 20, 6)
    assert p.coverage == pytest.approx((24 * 0.7 + 8 * 0.9) / 32)
    with pytest.raises(ValueError, match="no evaluation between 1 and 2 env steps"):
        pool(rows, 1, 2)


def test_the_table_and_the_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _write(tmp_path / "a", [(50000, 24, 0.5, 0.25, 0.5), (100000, 24, 0.7, 0.5, 0.25)])
    b = _write(tmp_path / "b", [(50000, 24, 0.6, 0.125, 0.375)])
    out = tmp_path / "v.png"
    assert main([str(out), f"A={a}", f"B={b / 'evaluations.csv'}", "--pool", "0-100000"]) == 0
    text = capsys.readouterr().out
    assert "| 50k | 25.0 / 50.0 / 50.0 | 12.5 / 37.5 / 60.0 |" in text
    assert "| 100k | 50.0 / 25.0 / 70.0 | - |" in text
    assert "| A | 48 | 18 (37.5 %) | 18 (37.5 %) | 60.0 % |" in text
    image = cv2.imread(str(out))
    assert image is not None and image.shape[1] > image.shape[0] > 100


def test_a_missing_run_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "v.png"), f"A={tmp_path / 'nowhere'}"]) == 2
    err = capsys.readouterr().err
    assert "nowhere does not exist" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["A=x", "--pool", "9-3"], "expected FROM-TO with FROM <= TO"),
        (["x"], "expected LABEL=PATH"),
    ],
)
def test_bad_flags_are_refused_by_the_parser(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stopped:
        main(["v.png", *argv])
    assert stopped.value.code == 2 and message in capsys.readouterr().err
