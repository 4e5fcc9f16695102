"""The explorable mask: walls and tall furniture out, floor under desks in, rotated partitions
rasterised by cell centre, sealed pockets excluded, cached per plan and grid."""

from __future__ import annotations

import numpy as np

from uav_lerobot.mapping import GridSpec, explorable_mask, floor_mask, obstacle_mask
from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.schema import FloorPlan, parse_floor_plan


def at(mask: np.ndarray, spec: GridSpec, x: float, y: float) -> bool:
    """The mask's value at the cell containing ``(x, y)``."""
    iy, ix = spec.world_to_cell(x, y)
    return bool(mask[int(iy), int(ix)])


def one_room(**extra: object) -> FloorPlan:
    """A 6 x 6 m room, with optional partitions/furniture."""
    return parse_floor_plan(
        {"name": "box", "split": "dev", "rooms": [{"id": "r", "rect": [0, 0, 6, 6]}], **extra}
    )


def test_walls_and_jambs_are_out_the_doorway_is_in(
    tiny_spec: GridSpec, tiny_explorable: np.ndarray
) -> None:
    m = tiny_explorable
    for x in (4.95, 5.05):  # the shared wall at x = 5 spans [4.94, 5.06]
        assert not at(m, tiny_spec, x, 0.75)
        assert not at(m, tiny_spec, x, 3.25)
        assert at(m, tiny_spec, x, 2.05)  # doorway (clear opening y in [1.4, 2.6])
    assert not at(m, tiny_spec, 4.95, 1.35) and not at(m, tiny_spec, 4.95, 2.65)  # jambs
    assert not at(m, tiny_spec, 0.05, 2.0) and not at(m, tiny_spec, 2.5, 3.95)  # outer walls
    assert not m[0].any() and not m[-1].any() and not m[:, 0].any() and not m[:, -1].any()


def test_floor_under_the_desk_is_in_the_tall_shelf_is_out(
    tiny_plan: FloorPlan, tiny_spec: GridSpec, tiny_explorable: np.ndarray
) -> None:
    assert at(tiny_explorable, tiny_spec, 1.2, 0.8)  # desk, 0.75 m tall
    assert not at(tiny_explorable, tiny_spec, 8.65, 3.15)  # shelf, 2.0 m tall
    obstacles = obstacle_mask(tiny_plan, tiny_spec)
    assert not at(obstacles, tiny_spec, 1.2, 0.8) and at(obstacles, tiny_spec, 8.65, 3.15)
    # No pocket in tiny: explorable = open floor.
    expected = floor_mask(tiny_plan, tiny_spec) & ~obstacles
    assert (tiny_explorable == expected).all()
    # Rooms 5x4 + 4x4 m minus walls, the doorway, the shelf: about 3200 cells of 1 dm^2.
    assert 3000 < np.count_nonzero(tiny_explorable) < 3600


def test_flight_height_decides_which_furniture_blocks(
    tiny_plan: FloorPlan, tiny_spec: GridSpec
) -> None:
    low = explorable_mask(tiny_plan, tiny_spec, flight_height=0.5)
    assert not at(low, tiny_spec, 1.2, 0.8)  # flying at 0.5 m, the desk is in the way


def corners_contain(
    corners: list[tuple[float, float]], px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """Point-in-convex-polygon by cross products (counter-clockwise corners)."""
    inside = np.ones(px.shape, dtype=bool)
    for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0
    return inside


def test_rotated_partition_is_rasterised_by_cell_centre() -> None:
    plan = one_room(walls=[{"id": "diag", "from": [1.0, 1.2], "to": [4.7, 4.1], "thickness": 0.15}])
    spec = GridSpec.for_plan(plan)
    (box,) = [b for b in scene_boxes(plan) if b.name == "partition_diag"]
    xs, ys = spec.cell_centers()
    on_wall = corners_contain(box.footprint(), xs, ys)
    blocked = obstacle_mask(plan, spec)
    room = (xs > 0.2) & (xs < 5.8) & (ys > 0.2) & (ys < 5.8)  # away from the outer walls
    assert (blocked[room] == on_wall[room]).all()
    assert np.count_nonzero(on_wall) > 50  # (4.7 m + 0.15) x 0.15 m is ~73 cells
    assert not explorable_mask(plan, spec)[on_wall].any()


def test_sealed_pockets_are_not_explorable() -> None:
    walls = [  # a 0.3 m closet in the south-east corner and a sealed 1.4 m cell in the north-west
        {"id": "closet_w", "from": [5.6, 0.0], "to": [5.6, 0.5]},
        {"id": "closet_n", "from": [5.6, 0.5], "to": [6.0, 0.5]},
        {"id": "cell_e", "from": [1.5, 6.0], "to": [1.5, 4.5]},
        {"id": "cell_s", "from": [1.5, 4.5], "to": [0.0, 4.5]},
    ]
    plan = one_room(walls=walls)
    spec = GridSpec.for_plan(plan)
    m = explorable_mask(plan, spec)
    open_floor = floor_mask(plan, spec) & ~obstacle_mask(plan, spec)
    assert at(open_floor, spec, 5.8, 0.25) and not at(m, spec, 5.8, 0.25)
    assert at(open_floor, spec, 0.75, 5.25) and not at(m, spec, 0.75, 5.25)
    assert at(m, spec, 3.0, 3.0)


def test_mask_is_cached_and_read_only(tiny_plan: FloorPlan, tiny_spec: GridSpec) -> None:
    first = explorable_mask(tiny_plan, tiny_spec)
    assert explorable_mask(tiny_plan, tiny_spec) is first
    assert not first.flags.writeable
    assert first.shape == tiny_spec.shape and first.dtype == bool
