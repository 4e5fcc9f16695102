"""The sector-clearance input (``--policy.clearance_sectors``): its geometry, its laws under the
map's rotations and mirror, and its way through the processor and the network."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from lerobot_policy_uav.clearance import (
    CLEARANCE_KEY,
    CLEARANCE_RADIUS_M,
    check_clearance_sectors,
    occupancy_clearance,
)
from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
from lerobot_policy_uav.networks import UAVEncoder, UAVNetworkSpec
from lerobot_policy_uav.observations import encode_observation
from lerobot_policy_uav.processor_uav_bc import (
    UAVObservationProcessorStep,
    make_uav_bc_pre_post_processors,
)

from uav_lerobot.envs.observations import MAP_CELL, MAP_SIZE
from uav_lerobot.mapping.cells import MapClass

FREE, OCCUPIED = int(MapClass.FREE), int(MapClass.OCCUPIED)


def _free_map(batch: int = 1) -> torch.Tensor:
    return torch.full((batch, MAP_SIZE, MAP_SIZE), FREE, dtype=torch.uint8)


def _random_maps(seed: int, batch: int) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    ids = rng.choice(4, size=(batch, MAP_SIZE, MAP_SIZE), p=[0.02, 0.1, 0.6, 0.28])
    return torch.from_numpy(ids.astype(np.uint8))


def _cell_centre(row: int, col: int) -> tuple[float, float]:
    """``(forward, left)`` metres of crop cell ``(row, col)``'s centre (egocentric.py)."""
    return (MAP_SIZE / 2 - row - 0.5) * MAP_CELL, (MAP_SIZE / 2 - col - 0.5) * MAP_CELL


def test_an_empty_map_reads_clear_in_every_sector() -> None:
    clearance = occupancy_clearance(_free_map(3), 16)
    assert clearance.shape == (3, 16) and clearance.dtype == torch.float32
    assert torch.equal(clearance, torch.ones(3, 16))


@pytest.mark.parametrize(("row", "col"), [(28, 32), (32, 36), (35, 31), (30, 29), (37, 37)])
def test_one_obstacle_cell_sets_the_distance_of_its_own_sector_only(row: int, col: int) -> None:
    ids = _free_map()
    ids[0, row, col] = OCCUPIED
    clearance = occupancy_clearance(ids, 16)[0]
    forward, left = _cell_centre(row, col)
    sector = round(math.atan2(left, forward) / (2 * math.pi / 16)) % 16
    expected = math.hypot(forward, left) / CLEARANCE_RADIUS_M
    assert clearance[sector].item() == pytest.approx(expected, abs=1e-6)
    assert torch.equal(clearance[torch.arange(16) != sector], torch.ones(15))


def test_a_wall_beside_the_drone_reads_nearest_at_a_right_angle() -> None:
    ids = _free_map()
    ids[0, :, 36] = OCCUPIED  # a wall along the drone's right side, 0.675 m from its centre
    clearance = occupancy_clearance(ids, 16)[0] * CLEARANCE_RADIUS_M
    assert clearance.argmin().item() == 12  # 270 degrees counter-clockwise: the right
    assert clearance[12].item() == pytest.approx(math.hypot(0.675, 0.075), abs=1e-6)
    assert torch.equal(clearance[:9], torch.full((9,), CLEARANCE_RADIUS_M))  # the left is clear


def test_obstacles_beyond_the_radius_and_unknown_cells_read_clear() -> None:
    ids = _free_map()
    ids[0, 0:10, :] = OCCUPIED  # > 3 m ahead
    ids[0, 30:34, 30:34] = int(MapClass.UNKNOWN)
    assert torch.equal(occupancy_clearance(ids, 8), torch.ones(1, 8))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), sectors=st.sampled_from([8, 16, 32]))
def test_turning_the_map_a_quarter_turn_shifts_the_sectors_a_quarter(
    seed: int, sectors: int
) -> None:
    ids = _random_maps(seed, 2)
    turned = torch.rot90(ids, 1, dims=(1, 2))  # what was ahead is now on the left
    expected = torch.roll(occupancy_clearance(ids, sectors), sectors // 4, dims=1)
    assert torch.equal(occupancy_clearance(turned, sectors), expected)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), sectors=st.sampled_from([8, 12, 16]))
def test_mirroring_the_map_mirrors_the_sectors(seed: int, sectors: int) -> None:
    """The flip augmentation mirrors the map left-right; the clearance must follow."""
    ids = _random_maps(seed, 2)
    clearance = occupancy_clearance(ids, sectors)
    mirrored = occupancy_clearance(torch.flip(ids, dims=(2,)), sectors)
    assert torch.equal(mirrored, clearance[:, (-torch.arange(sectors)) % sectors])
    assert bool(((clearance >= 0) & (clearance <= 1)).all())


@pytest.mark.parametrize("bad", [1, 3, -4, True, 2.0])
def test_clearance_sectors_other_than_0_or_at_least_4_are_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="clearance_sectors must be 0"):
        check_clearance_sectors(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="clearance_sectors"):
        UAVNetworkSpec(clearance_sectors=bad)  # type: ignore[arg-type]


def test_the_dataset_and_env_encodings_give_the_same_clearance(env_frames) -> None:
    item = env_frames.dataset[3]
    frame = {k: v.unsqueeze(0) for k, v in item.items() if k.startswith("observation.")}
    env = {
        f"observation.{k}": torch.as_tensor(v).unsqueeze(0)
        for k, v in env_frames.observations[3].items()
    }
    from_dataset = encode_observation(frame, "O4", 4.0, 2, clearance_sectors=16)[CLEARANCE_KEY]
    from_env = encode_observation(env, "O4", 4.0, 2, clearance_sectors=16)[CLEARANCE_KEY]
    assert torch.equal(from_dataset, from_env)
    expected = occupancy_clearance(
        torch.as_tensor(env_frames.observations[3]["occupancy"])[None], 16
    )
    assert torch.equal(from_env, expected)


def test_without_the_setting_no_clearance_is_computed(env_frames) -> None:
    env = {
        f"observation.{k}": torch.as_tensor(v).unsqueeze(0)
        for k, v in env_frames.observations[0].items()
    }
    assert CLEARANCE_KEY not in encode_observation(env, "O7", 4.0, 2)


def test_the_config_carries_the_setting_to_its_processor_and_network(make_config) -> None:
    config = make_config("O7", clearance_sectors=16)
    preprocessor, _ = make_uav_bc_pre_post_processors(config)
    step = next(s for s in preprocessor.steps if isinstance(s, UAVObservationProcessorStep))
    assert step.get_config()["clearance_sectors"] == 16
    # A processor saved before the setting existed computes no clearance.
    saved = {k: v for k, v in step.get_config().items() if k != "clearance_sectors"}
    assert UAVObservationProcessorStep(**saved).clearance_sectors == 0
    plain, with_clearance = (
        UAVEncoder(make_config("O7").network_spec()),
        UAVEncoder(config.network_spec()),
    )
    assert with_clearance.output_dim == plain.output_dim
    assert with_clearance.flat.in_features == plain.flat.in_features + 16


def test_the_policy_acts_on_the_clearance(env_frames, make_config) -> None:
    """Same map classes elsewhere, a wall cell moved next to the drone: the action changes
    only through the clearance (the policy's map input is pooled 2x2 and the cell stays in
    its block)."""
    torch.manual_seed(0)
    config = make_config("O4", clearance_sectors=16)
    policy = UAVBCPolicy(config).eval()
    preprocessor, _ = make_uav_bc_pre_post_processors(config)
    obs = {
        f"observation.{k}": torch.as_tensor(v).unsqueeze(0)
        for k, v in env_frames.observations[0].items()
        if k in ("occupancy", "depth_line", "semantic_line")
    }
    near, far = dict(obs), dict(obs)
    near["observation.occupancy"] = obs["observation.occupancy"].clone()
    far["observation.occupancy"] = obs["observation.occupancy"].clone()
    block = near["observation.occupancy"][0, 28:30, 34:36]  # a 2x2 block beside the drone
    block[:] = FREE
    block[1, 0] = OCCUPIED  # the block's nearest cell to the drone: 0.53 m from its centre
    far["observation.occupancy"][0, 28:30, 34:36] = FREE
    far["observation.occupancy"][0, 28, 35] = OCCUPIED  # the same block's farthest: 0.74 m
    near_in, far_in = preprocessor(near), preprocessor(far)
    assert torch.equal(near_in["observation.occupancy"], far_in["observation.occupancy"])
    assert not torch.equal(near_in[CLEARANCE_KEY], far_in[CLEARANCE_KEY])
    with torch.no_grad():
        assert not torch.equal(policy.select_action(near_in), policy.select_action(far_in))
