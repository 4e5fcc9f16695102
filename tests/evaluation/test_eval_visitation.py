"""Visitation masks and the figures drawn from them."""

import numpy as np
import pytest

from uav_lerobot.evaluation.plots import coverage_bar_chart, visitation_figure
from uav_lerobot.evaluation.visitation import PackedMask, VisitationMap, observed_mask, swept_mask
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.scenes.catalog import load_scene

SPEC = GridSpec(origin=(0.0, 0.0), shape=(40, 60), resolution=0.1)


def test_swept_mask_covers_the_path_with_the_drone_width():
    mask = swept_mask(SPEC, [(1.0, 2.0), (4.0, 2.0)], radius_m=0.3)
    iy, ix = SPEC.world_to_cell(np.array([1.0, 2.5, 4.0]), np.array([2.0, 2.0, 2.0]))
    assert mask[iy, ix].all()
    column = mask[:, ix[1]]
    assert 5 <= column.sum() <= 7  # about 0.6 m across at 0.1 m cells
    assert not mask[:, :5].any() and not mask[:, 46:].any()  # nothing far beyond the ends
    assert not mask[30:].any()


def test_swept_mask_marks_a_single_position():
    mask = swept_mask(SPEC, [(3.0, 2.0)], radius_m=0.3)
    assert mask[20, 30] and 9 <= mask.sum() <= 49


def test_packed_mask_round_trips():
    rng = np.random.default_rng(0)
    mask = rng.random((37, 53)) > 0.5
    assert np.array_equal(PackedMask.pack(mask).unpack(), mask)


def test_observed_mask_is_everything_known():
    states = np.full((2, 3), int(CellState.UNKNOWN), np.uint8)
    states[0, 0], states[1, 2] = int(CellState.FREE), int(CellState.OCCUPIED)
    assert observed_mask(states).tolist() == [[True, False, False], [False, False, True]]


def test_visitation_map_averages_over_episodes():
    vmap = VisitationMap(SPEC)
    a = np.zeros(SPEC.shape, bool)
    b = np.zeros(SPEC.shape, bool)
    a[0, 0] = b[0, 0] = a[1, 1] = True
    vmap.add(a, b, (0.0, 0.0, 0.0))
    vmap.add(b, b, (1.0, 1.0, 0.0))
    swept, observed = vmap.fractions()
    assert vmap.n_episodes == 2
    assert swept[0, 0] == 1.0 and swept[1, 1] == 0.5 and observed[1, 1] == 0.0
    with pytest.raises(ValueError):
        vmap.add(np.zeros((3, 3), bool), b, (0.0, 0.0, 0.0))


def test_figures_are_rgb_images():
    chart = coverage_bar_chart({"a": {"s1": (50.0, 10.0)}, "b": {"s1": (80.0, 5.0)}}, ["s1", "s2"])
    assert chart.dtype == np.uint8 and chart.ndim == 3 and chart.shape[2] == 3
    assert (chart != 255).any()
    plan = load_scene("tiny")
    spec = GridSpec.for_plan(plan)
    vmap = VisitationMap(spec)
    start = plan.evaluation_starts.poses()[0]
    swept = swept_mask(spec, [start[:2], (start[0] + 1.0, start[1])], 0.3)
    vmap.add(swept, swept, start)
    fig = visitation_figure(plan, vmap, "test")
    assert fig.dtype == np.uint8 and fig.shape[2] == 3 and fig.shape[1] > fig.shape[0]  # 2 panels
