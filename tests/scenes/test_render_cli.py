"""Top-down rendering and the ``uav-scenes`` CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from uav_lerobot.scenes.catalog import SCENE_NAMES, load_scene
from uav_lerobot.scenes.render import (
    DOOR_COLOR,
    MARGIN_M,
    START_COLOR,
    WALL_COLOR,
    WorldToPixel,
    floor_plan_image,
)

CLI = [sys.executable, "-m", "uav_lerobot.scenes.cli"]


def _has_color(img: np.ndarray, rgb: tuple[int, int, int]) -> bool:
    return bool(np.all(img == np.array(rgb, dtype=np.uint8), axis=-1).any())


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_image_of_every_scene(name: str) -> None:
    plan = load_scene(name)
    img, to_px = floor_plan_image(plan, px_per_m=20)
    b = plan.bounds
    assert img.dtype == np.uint8 and img.shape[2] == 3
    assert img.shape[1] == pytest.approx((b.width + 2 * MARGIN_M) * 20, abs=1)
    assert img.shape[0] == pytest.approx((b.height + 2 * MARGIN_M) * 20, abs=1)
    for color in (DOOR_COLOR, WALL_COLOR, START_COLOR):
        assert _has_color(img, color), (name, color)


def test_world_to_pixel_puts_north_up() -> None:
    to_px = WorldToPixel(px_per_m=10, x_min=-1, y_max=5)
    assert to_px(-1, 5) == (0, 0)
    assert to_px(0, 4) == (10, 10)
    col, row = to_px(0, 0)
    assert row > to_px(0, 1)[1] and col == 10
    assert to_px.many(np.array([[-1, 5], [0, 4]])).tolist() == [[0, 0], [10, 10]]


def test_image_geometry_and_options() -> None:
    plan = load_scene("tiny")
    img, to_px = floor_plan_image(plan, px_per_m=40)
    # A wall centre line is dark, a room centre has the floor tint, the door jamb is orange.
    assert tuple(img[to_px(2.5, 0.0)[::-1]]) == WALL_COLOR
    door = plan.doors[0]
    jamb = to_px(door.center[0], door.center[1] + door.width / 2 + 0.04)
    assert tuple(img[jamb[::-1]]) == DOOR_COLOR
    no_starts, _ = floor_plan_image(plan, px_per_m=40, starts=False)
    assert _has_color(img, START_COLOR) and not _has_color(no_starts, START_COLOR)
    big, _ = floor_plan_image(plan, px_per_m=80)
    assert big.shape[0] == pytest.approx(2 * img.shape[0], abs=2)
    with pytest.raises(ValueError):
        floor_plan_image(plan, px_per_m=0)


def test_cli_render(tmp_path: Path) -> None:
    out = tmp_path / "maps" / "a.png"
    result = _run("render", "--scene=test_A", f"--out={out}", "--px-per-m=25")
    assert result.returncode == 0, result.stderr
    img = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    b = load_scene("test_A").bounds
    assert img.shape[1] == pytest.approx((b.width + 2 * MARGIN_M) * 25, abs=1)
    assert _has_color(img, DOOR_COLOR)


def test_cli_list() -> None:
    result = _run("list")
    assert result.returncode == 0, result.stderr
    for name in SCENE_NAMES:
        assert name in result.stdout
    tests_only = _run("list", "--split=test")
    assert "test_B" in tests_only.stdout and "train_1" not in tests_only.stdout


def test_cli_errors_and_help(tmp_path: Path) -> None:
    unknown = _run("explode")
    assert unknown.returncode == 2 and "unknown command 'explode'" in unknown.stderr
    bad_scene = _run("render", "--scene=test_Z", f"--out={tmp_path / 'x.png'}")
    assert bad_scene.returncode == 2 and "test_A" in bad_scene.stderr
    assert not (tmp_path / "x.png").exists()
    assert _run().returncode == 2
    help_ = _run("render", "--help")
    assert help_.returncode == 0 and "pixels per metre" in help_.stdout


def test_console_script_is_installed() -> None:
    script = Path(sys.executable).parent / "uav-scenes"
    if not script.exists():
        pytest.skip("uav-scenes console script not installed in this environment")
    result = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "render" in result.stdout
