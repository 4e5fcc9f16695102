"""A batched vector env: several :class:`ExploreEnv` per worker process, observations in shared memory.

One env step costs ~0.2-0.3 ms here, about what a pipe round trip costs, so gymnasium's
``AsyncVectorEnv`` (one env per process) spends as much time talking as stepping. This vector
env gives each of ``num_workers`` processes a contiguous group of envs that it steps in a loop,
writes observations straight into shared-memory arrays, and sends back only rewards, flags and
infos. Autoreset follows gymnasium's ``SAME_STEP`` mode: when an episode ends, the returned
observation is the next episode's first one and ``infos["final_obs"]`` / ``infos["final_info"]``
hold the last one (what LeRobot's eval and off-policy RL expect).
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_lerobot.envs.explore_env import ExploreEnv


def _split(num_envs: int, num_workers: int) -> list[range]:
    bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
    return [range(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def _shared_arrays(
    space: spaces.Dict, num_envs: int, names: dict[str, str] | None
) -> tuple[dict[str, np.ndarray], dict[str, SharedMemory]]:
    """Attach to (names given) or create one shared buffer per observation key."""
    arrays, blocks = {}, {}
    for key, sub in space.spaces.items():
        shape = (num_envs, *sub.shape)
        nbytes = int(np.prod(shape)) * np.dtype(sub.dtype).itemsize
        if names is None:
            block = SharedMemory(create=True, size=max(nbytes, 1))
        else:
            block = SharedMemory(name=names[key])
        blocks[key] = block
        arrays[key] = np.ndarray(shape, dtype=sub.dtype, buffer=block.buf)
    return arrays, blocks


def _stack_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Batch per-env info dicts the way gymnasium's ``VectorEnv._add_info`` does, in one pass.

    Each key becomes an array over envs (numeric scalars and arrays keep their dtype, anything
    else is an object array) with a boolean ``_key`` mask of the envs that reported it. This is
    ~5x cheaper than calling ``_add_info`` per env and key, which matters at ~0.2 ms per step.
    """
    n = len(infos)
    keys: dict[str, None] = {}
    for info in infos:
        keys.update(dict.fromkeys(info))
    out: dict[str, Any] = {}
    for key in keys:
        present = [i for i, info in enumerate(infos) if key in info]
        sample = infos[present[0]][key]
        if type(sample) in (int, float, bool) or isinstance(sample, np.number):
            array = np.zeros(n, dtype=type(sample))
        elif isinstance(sample, np.ndarray):
            array = np.zeros((n, *sample.shape), dtype=sample.dtype)
        else:
            array = np.full(n, None, dtype=object)
        mask = np.zeros(n, dtype=np.bool_)
        for i in present:
            array[i] = infos[i][key]
            mask[i] = True
        out[key], out[f"_{key}"] = array, mask
    return out


def _write(arrays: dict[str, np.ndarray], index: int, obs: dict[str, np.ndarray]) -> None:
    for key, value in obs.items():
        arrays[key][index] = value


def _worker(
    conn: Connection,
    indices: range,
    env_kwargs: dict[str, Any],
    shm_names: dict[str, str],
    num_envs: int,
) -> None:
    """Worker loop: own the envs ``indices``, answer reset/step/render/close commands."""
    envs = [ExploreEnv(**env_kwargs) for _ in indices]
    arrays, blocks = _shared_arrays(envs[0].observation_space, num_envs, shm_names)
    try:
        while True:
            cmd, payload = conn.recv()
            if cmd == "reset":
                seeds, options = payload
                infos = []
                for k, (i, env) in enumerate(zip(indices, envs, strict=True)):
                    obs, info = env.reset(seed=seeds[k], options=options)
                    _write(arrays, i, obs)
                    infos.append(info)
                conn.send(infos)
            elif cmd == "step":
                results = []
                for k, (i, env) in enumerate(zip(indices, envs, strict=True)):
                    obs, reward, terminated, truncated, info = env.step(payload[k])
                    final = None
                    if terminated or truncated:
                        final = (obs, info)
                        obs, info = env.reset()
                    _write(arrays, i, obs)
                    results.append((reward, terminated, truncated, info, final))
                conn.send(results)
            elif cmd == "render":
                conn.send([env.render() for env in envs])
            elif cmd == "call":
                name, args = payload
                conn.send([getattr(env, name)(*args) for env in envs])
            elif cmd == "close":
                conn.send(None)
                return
    except (KeyboardInterrupt, EOFError):
        return
    finally:
        for block in blocks.values():
            block.close()


class BatchedVectorEnv(VectorEnv):
    """``num_envs`` exploration envs stepped by ``num_workers`` processes (0: in-process).

    Args:
        num_envs: number of sub-envs.
        env_kwargs: keyword arguments of :class:`ExploreEnv`, shared by all sub-envs.
        num_workers: worker processes (default 2, one per core); 0 steps all envs in this process.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}

    def __init__(self, num_envs: int, env_kwargs: dict[str, Any] | None = None, num_workers: int = 2):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if num_workers < 0:
            raise ValueError(f"num_workers must be >= 0, got {num_workers}")
        self.env_kwargs = dict(env_kwargs or {})
        self.num_envs = num_envs
        probe = ExploreEnv(**self.env_kwargs)
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = self.env_kwargs.get("render_mode")
        self._closed = False
        self._groups = _split(num_envs, num_workers) if num_workers > 0 else []
        if num_workers == 0:
            self._local_envs = [probe, *(ExploreEnv(**self.env_kwargs) for _ in range(num_envs - 1))]
            self._arrays = {
                k: np.zeros((num_envs, *s.shape), s.dtype)
                for k, s in self.single_observation_space.spaces.items()
            }
            self._blocks: dict[str, SharedMemory] = {}
            self._conns: list[Connection] = []
            self._procs: list[mp.Process] = []
            return
        probe.close()
        self._local_envs = []
        self._arrays, self._blocks = _shared_arrays(self.single_observation_space, num_envs, None)
        names = {k: b.name for k, b in self._blocks.items()}
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        for group in self._groups:
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(child, group, self.env_kwargs, names, num_envs),
                daemon=True,
            )
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)

    def _observations(self) -> dict[str, np.ndarray]:
        return {k: v.copy() for k, v in self._arrays.items()}

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every sub-env; an int ``seed`` seeds sub-env ``i`` with ``seed + i``."""
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seed)}")
            seeds = list(seed)
        reset_infos: list[dict[str, Any]] = [{}] * self.num_envs
        if self._local_envs:
            for i, env in enumerate(self._local_envs):
                obs, reset_infos[i] = env.reset(seed=seeds[i], options=options)
                _write(self._arrays, i, obs)
        else:
            for conn, group in zip(self._conns, self._groups, strict=True):
                conn.send(("reset", ([seeds[i] for i in group], options)))
            for conn, group in zip(self._conns, self._groups, strict=True):
                for i, info in zip(group, conn.recv(), strict=True):
                    reset_infos[i] = info
        return self._observations(), _stack_infos(reset_infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with its row of ``actions``; autoreset finished ones (same step)."""
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        rewards = np.zeros(self.num_envs, np.float64)
        terminations = np.zeros(self.num_envs, np.bool_)
        truncations = np.zeros(self.num_envs, np.bool_)
        step_infos: list[dict[str, Any]] = [{}] * self.num_envs
        finals: dict[str, Any] = {}

        def collect(i: int, result: tuple) -> None:
            nonlocal finals
            reward, terminated, truncated, info, final = result
            rewards[i], terminations[i], truncations[i] = reward, terminated, truncated
            step_infos[i] = info
            if final is not None:
                finals = self._add_info(finals, {"final_obs": final[0], "final_info": final[1]}, i)

        if self._local_envs:
            for i, env in enumerate(self._local_envs):
                obs, reward, terminated, truncated, info = env.step(actions[i])
                final = None
                if terminated or truncated:
                    final = (obs, info)
                    obs, info = env.reset()
                _write(self._arrays, i, obs)
                collect(i, (reward, terminated, truncated, info, final))
        else:
            for conn, group in zip(self._conns, self._groups, strict=True):
                conn.send(("step", actions[group.start : group.stop]))
            for conn, group in zip(self._conns, self._groups, strict=True):
                for i, result in zip(group, conn.recv(), strict=True):
                    collect(i, result)
        infos = _stack_infos(step_infos)
        infos.update(finals)
        return self._observations(), rewards, terminations, truncations, infos

    def call(self, name: str, *args: Any) -> tuple[Any, ...]:
        """Call method ``name`` on every sub-env and return the results in env order."""
        if self._local_envs:
            return tuple(getattr(env, name)(*args) for env in self._local_envs)
        for conn in self._conns:
            conn.send(("call", (name, args)))
        return tuple(r for conn in self._conns for r in conn.recv())

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each sub-env's ``render()`` frame."""
        if self.render_mode != "rgb_array":
            return None
        if self._local_envs:
            return tuple(env.render() for env in self._local_envs)
        for conn in self._conns:
            conn.send(("render", None))
        return tuple(f for conn in self._conns for f in conn.recv())

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers and free the shared memory."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        for block in self._blocks.values():
            block.close()
            block.unlink()
        for env in self._local_envs:
            env.close()
