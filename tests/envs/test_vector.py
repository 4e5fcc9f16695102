"""The batched vector env matches independent single envs and autoresets on the same step."""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from multiprocessing.shared_memory import SharedMemory

import numpy as np
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.vector import (
    _ASLEEP,
    BatchedVectorEnv,
    EnvGroup,
    StepTable,
    WorkerError,
    _worker,
)

KWARGS = {"scene": "tiny", "observations": "O6", "time_limit_s": 2.0}


def _single_rollouts(num_envs: int, actions: np.ndarray, seed: int) -> list[list[dict]]:
    """Reference: each env alone, with SAME_STEP autoreset done by hand."""
    out = []
    for i in range(num_envs):
        env = ExploreEnv(**KWARGS)
        obs, _ = env.reset(seed=seed + i)
        frames = [obs]
        for a in actions[:, i]:
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                obs, _ = env.reset()
            frames.append(obs)
        out.append(frames)
    return out


@pytest.mark.parametrize("num_workers", [0, 1, 2])
def test_vector_env_equals_single_envs(num_workers: int) -> None:
    num_envs, steps, seed = 3, 30, 5
    rng = np.random.default_rng(0)
    actions = rng.uniform([0, -1], [1, 1], size=(steps, num_envs, 2)).astype(np.float32)
    reference = _single_rollouts(num_envs, actions, seed)
    venv = BatchedVectorEnv(num_envs, KWARGS, num_workers=num_workers)
    try:
        obs, infos = venv.reset(seed=seed)
        assert venv.observation_space.contains(obs)
        ended = 0
        for t in range(steps):
            for i in range(num_envs):
                for key in obs:
                    np.testing.assert_array_equal(obs[key][i], reference[i][t][key])
            obs, rewards, terms, truncs, infos = venv.step(actions[t])
            assert rewards.shape == (num_envs,)
            done = terms | truncs
            if done.any():
                assert infos["_final_obs"].tolist() == done.tolist()
                for i in np.flatnonzero(done):
                    assert infos["final_info"]["time_s"][i] > 0
            ended += int(done.sum())
        assert ended >= 3 * num_envs  # 2 s episodes: each env ended three times
    finally:
        venv.close()


@pytest.mark.parametrize("steps_per_stage", [None, 4])
def test_prepared_resets_start_the_same_episodes_as_resetting(steps_per_stage: int | None) -> None:
    # Spares prepared in idle time must start exactly the episode a reset would, episode after
    # episode. With every stage run before each step every autoreset is a swap of a finished
    # spare; with one stage every 4 steps, episodes also end while their spare is halfway
    # through its reset (which the autoreset finishes), and a call() restarts a spare's reset.
    num_envs, steps, seed = 2, 30, 11
    rng = np.random.default_rng(1)
    actions = rng.uniform([0, -1], [1, 1], size=(steps, num_envs, 2)).astype(np.float32)
    reference = _single_rollouts(num_envs, actions, seed)
    table = StepTable.probe(ExploreEnv(**KWARGS))
    arrays, _ = table.allocate(num_envs, shared=False)
    group = EnvGroup(range(num_envs), KWARGS, table, arrays, prepare_resets=True)
    group.reset([seed + i for i in range(num_envs)], None)
    swaps = finished_halfway = restarts = 0
    for t in range(steps):
        for i in range(num_envs):
            for key in table.obs_keys:
                np.testing.assert_array_equal(arrays[f"obs/{key}"][i], reference[i][t][key])
        if steps_per_stage is None:
            while group.prepare_stage():
                pass
        elif t % steps_per_stage == 0:  # a spare reset spans several steps
            group.prepare_stage()
            if group._preparing is not None and t % 5 == 2:
                group.call("render", ())
                assert group._preparing is None
                restarts += 1
        before, halfway = list(group.envs), group._preparing
        arrays["action"][:] = actions[t]
        _, finals = group.step()
        swapped = sum(a is not b for a, b in zip(before, group.envs, strict=True))
        swaps += swapped
        if halfway is not None and group.indices[halfway[0]] in [i for i, _, _ in finals]:
            finished_halfway += 1
        if steps_per_stage is None:
            assert len(finals) == swapped
    assert swaps >= (3 * num_envs if steps_per_stage is None else 1)  # 8-step episodes
    assert finished_halfway >= (0 if steps_per_stage is None else 1)
    assert restarts >= (0 if steps_per_stage is None else 1)


def test_reset_in_stages_pauses_and_returns_what_reset_returns() -> None:
    staged, plain = ExploreEnv(**KWARGS), ExploreEnv(**KWARGS)
    stages = staged.reset_in_stages(seed=4)
    pauses = 0
    while True:
        try:
            next(stages)
            pauses += 1
        except StopIteration as done:
            obs, info = done.value
            break
    assert pauses == 2
    expected_obs, expected_info = plain.reset(seed=4)
    for key, value in expected_obs.items():
        np.testing.assert_array_equal(obs[key], value)
    assert info["coverage"] == expected_info["coverage"] > 0
    np.testing.assert_array_equal(info["pose"], expected_info["pose"])


def test_no_spares_when_steps_draw_random_numbers() -> None:
    kwargs = {**KWARGS, "depth_noise_std": 0.01}
    table = StepTable.probe(ExploreEnv(**kwargs))
    arrays, _ = table.allocate(1, shared=False)
    group = EnvGroup(range(1), kwargs, table, arrays, prepare_resets=True)
    assert group.spares is None
    group.reset([0], None)
    assert not group.prepare_stage()


def test_vector_env_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        BatchedVectorEnv(0, KWARGS)
    venv = BatchedVectorEnv(2, KWARGS, num_workers=0)
    with pytest.raises(ValueError, match="seeds"):
        venv.reset(seed=[1, 2, 3])
    venv.close()


def test_stacked_infos_match_gymnasium_add_info() -> None:
    from uav_lerobot.envs.vector import _stack_infos

    env = ExploreEnv(**KWARGS)
    _, reset_info = env.reset(seed=0)
    step_info = env.step(np.array([0.5, 0.2], np.float32))[4]
    infos = [step_info, reset_info, step_info]  # env 1 was just autoreset: no reward terms
    venv = BatchedVectorEnv(3, KWARGS, num_workers=0)
    expected: dict = {}
    for i, info in enumerate(infos):
        expected = venv._add_info(expected, info, i)
    _assert_same_infos(_stack_infos(infos), expected)
    venv.close()


def _assert_same_infos(got: dict, expected: dict) -> None:
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, dict):
            _assert_same_infos(got[key], value)
            continue
        assert got[key].dtype == value.dtype, key
        if key == "final_obs":  # an object array of observation dicts (None: not ended)
            for g, e in zip(got[key], value, strict=True):
                assert (g is None) == (e is None)
                for k in e or {}:
                    np.testing.assert_array_equal(g[k], e[k])
        else:
            np.testing.assert_array_equal(got[key], value)


def test_final_infos_match_gymnasium_add_info() -> None:
    """Envs 0 and 2 of 4 ended: ``final_obs`` / ``final_info`` as ``_add_info`` builds them."""
    env = ExploreEnv(**KWARGS)
    obs, _ = env.reset(seed=0)
    ended = []
    for i in (0, 2):
        obs, _, _, _, info = env.step(np.array([0.5, 0.2 * i], np.float32))
        ended.append((i, obs, info))
    venv = BatchedVectorEnv(4, KWARGS, num_workers=0)
    expected: dict = {}
    for i, obs, info in ended:
        expected = venv._add_info(expected, {"final_obs": obs, "final_info": info}, i)
    _assert_same_infos(venv._finals(ended), expected)
    venv.close()


def test_a_failed_call_raises_and_leaves_the_pipes_in_step() -> None:
    venv = BatchedVectorEnv(4, KWARGS, num_workers=1)
    try:
        venv.reset(seed=0)
        with pytest.raises(AttributeError, match="no_such_method"):
            venv.call("no_such_method")
        # The workers' failure replies were taken off the pipes: the next commands get their
        # own replies, in env order.
        assert venv.call("spawn") == ("train",) * 4
        obs, _ = venv.reset(seed=[5, 6, 7, 8])
        single = ExploreEnv(**KWARGS)
        np.testing.assert_array_equal(obs["occupancy"][3], single.reset(seed=8)[0]["occupancy"])
        venv.step(np.zeros((4, 2), np.float32))
    finally:
        venv.close()


@pytest.mark.parametrize("asleep", [False, True], ids=["spinning", "asleep"])
def test_a_dead_worker_is_reported_not_waited_for(asleep: bool) -> None:
    # Past spin_s without a step a worker sleeps on its pipe, and the next step wakes it with a
    # message: sending to a dead one breaks the pipe, which must read as the worker's death too.
    venv = BatchedVectorEnv(2, KWARGS, num_workers=1, **({"spin_s": 0.001} if asleep else {}))
    try:
        venv.reset(seed=0)
        if asleep:
            deadline = time.monotonic() + 10.0
            while not venv._worker_words(0)[_ASLEEP] and time.monotonic() < deadline:
                time.sleep(0.01)
            assert venv._worker_words(0)[_ASLEEP]
        venv._procs[0].kill()
        venv._procs[0].join()
        with pytest.raises(RuntimeError, match="worker 0 died"):
            venv.step(np.zeros((2, 2), np.float32))
    finally:
        venv.close()


def test_a_worker_reports_failures_with_their_traceback() -> None:
    # A failed command (here a reset onto an unknown scene) is answered with the traceback and
    # the worker goes on; a failed step is reported the same way, then the worker stops.
    table = StepTable.probe(ExploreEnv(**KWARGS))
    arrays, blocks = table.allocate(2)
    control = SharedMemory(create=True, size=8 * 4)
    words = np.ndarray((4,), np.int64, buffer=control.buf)
    words[:] = 0
    names = dict(zip(table.fields, (b.name for b in blocks), strict=True))
    names["control"] = control.name
    parent, child = mp.Pipe()
    worker = threading.Thread(
        target=_worker, args=(child, 0, range(1, 2), KWARGS, table, names, 2, 0.001, ())
    )
    worker.start()
    try:
        parent.send(("reset", ([0], {"scene": "no_such_scene"})))
        failed = parent.recv()
        assert isinstance(failed, WorkerError)
        assert "unknown scene 'no_such_scene'" in failed.traceback
        parent.send(("call", ("spawn", ())))
        assert parent.recv() == ["train"]
        words[0] = 1  # step 1, but the env was never reset
        worker.join(timeout=30)
        assert not worker.is_alive()
        failed = parent.recv()
        assert isinstance(failed, WorkerError) and "call reset() first" in failed.traceback
        assert (words[1], words[2]) == (1, 1)  # step 1 acknowledged, a reply waiting
    finally:
        del arrays, words
        for block in (*blocks, control):
            block.close()
            block.unlink()
