"""A compact replay buffer for vector-env transitions: each observation is stored once.

Rows hold observations in the env's own compact dtypes (class maps as uint8 ids, lines as
float32/uint8), so 500k O4 transitions take ~2.2 GB. A row that starts a transition also holds
its action, reward and ``terminated`` flag and points (``next_row``) at the row holding the next
observation, which is the next transition's start row unless the episode ended there; then the
final observation gets a row of its own (never sampled as a transition start).

Ring overwrite is safe without bookkeeping: a transition row always points at a newer row, and
rows are overwritten oldest first, so a transition is overwritten before its next observation is.
The same holds along a chain of ``next_row`` links, which is what n-step returns follow
(:meth:`ReplayBuffer.batch` with ``n_step > 1``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

OBS_PREFIX = "observation."


def _device_mover(device: str | torch.device) -> Any:
    """A function moving a host tensor to ``device`` (through pinned memory for CUDA)."""
    if torch.device(device).type != "cuda":
        return lambda t: t.to(device)
    return lambda t: t.pin_memory().to(device, non_blocking=True)


class ReplayBuffer:
    """Transitions ``(o, a, r, o', terminated)`` from ``num_envs`` parallel envs.

    Args:
        capacity: rows (transitions plus one row per episode end; the oldest are overwritten).
        observation_space: the single env's Dict observation space (keys, shapes, dtypes).
        action_dim: action width.
        num_envs: envs whose steps :meth:`add` receives together.
    """

    def __init__(
        self, capacity: int, observation_space: spaces.Dict, action_dim: int = 2, num_envs: int = 1
    ) -> None:
        if capacity < 8 * num_envs:  # in-flight rows must never be the ones overwritten
            raise ValueError(f"capacity {capacity} is too small for {num_envs} envs")
        self.capacity = capacity
        self.num_envs = num_envs
        self.obs = {
            key: np.zeros((capacity, *space.shape), dtype=space.dtype)
            for key, space in observation_space.spaces.items()
        }
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, np.bool_)
        self.next_row = np.full(capacity, -1, np.int64)
        self.is_start = np.zeros(capacity, np.bool_)  # a complete transition starts here
        self._cursor = 0  # next row to write
        self._rows_written = 0
        self._pending = np.full(num_envs, -1, np.int64)  # row of each env's current observation

    # ------------------------------------------------------------------ writing
    def _write_row(self, obs: Mapping[str, np.ndarray], index: int | None = None) -> int:
        row = self._cursor
        self.is_start[row] = False
        self.next_row[row] = -1
        for key, store in self.obs.items():
            store[row] = obs[key] if index is None else obs[key][index]
        self._cursor = (row + 1) % self.capacity
        self._rows_written += 1
        return row

    def start(self, obs: Mapping[str, np.ndarray]) -> None:
        """Store the first observations of all envs (batched, after ``reset``)."""
        for e in range(self.num_envs):
            self._pending[e] = self._write_row(obs, e)

    def add(
        self,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminations: np.ndarray,
        truncations: np.ndarray,
        next_obs: Mapping[str, np.ndarray],
        final_obs: Mapping[int, Mapping[str, np.ndarray]] | None = None,
    ) -> None:
        """Record one vector-env step (gymnasium ``SAME_STEP`` autoreset).

        ``next_obs`` is what ``step`` returned: for an env whose episode ended it is already the
        next episode's first observation, and ``final_obs[e]`` must hold its last one.
        """
        if (self._pending < 0).any():
            raise RuntimeError("call start(obs) with the reset observations before add()")
        final_obs = final_obs or {}
        for e in range(self.num_envs):
            row = int(self._pending[e])
            self.action[row] = actions[e]
            self.reward[row] = rewards[e]
            self.terminated[row] = terminations[e]
            if terminations[e] or truncations[e]:
                if e not in final_obs:
                    raise ValueError(f"env {e} ended its episode but final_obs[{e}] is missing")
                self.next_row[row] = self._write_row(final_obs[e])
            else:
                self.next_row[row] = self._write_row(next_obs, e)
            self.is_start[row] = True
            self._pending[e] = (
                self._write_row(next_obs, e)
                if terminations[e] or truncations[e]
                else self.next_row[row]
            )

    def add_episode(
        self,
        observations: Mapping[str, np.ndarray],
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: bool,
    ) -> int:
        """Store one recorded episode of ``T`` frames (dataset convention: frame ``t`` holds
        ``o_t``, ``a_t`` and ``r_t``). Its last transition is kept only when ``terminated``
        (its next observation does not matter then); a truncated episode's last frame has no
        stored successor, so it is dropped. Returns the transitions stored."""
        length = len(actions)
        if length == 0:
            return 0
        rows = [self._write_row(observations, t) for t in range(length)]
        usable = length if terminated else length - 1
        for t in range(usable):
            row = rows[t]
            self.action[row] = actions[t]
            self.reward[row] = rewards[t]
            last = t == length - 1
            self.terminated[row] = last and terminated
            self.next_row[row] = row if last else rows[t + 1]
            self.is_start[row] = True
        return usable

    # ------------------------------------------------------------------ reading
    @property
    def rows(self) -> int:
        """Rows holding data (transitions, episode ends and in-flight observations)."""
        return min(self._rows_written, self.capacity)

    @property
    def size(self) -> int:
        """Complete transitions currently stored."""
        return int(self.is_start.sum())

    def sample_rows(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """``batch_size`` transition rows drawn uniformly (with replacement)."""
        filled = self.rows
        starts = int(self.is_start[:filled].sum())
        if starts == 0:
            raise RuntimeError("the replay buffer holds no complete transition yet")
        picked: list[np.ndarray] = []
        need = batch_size
        while need > 0:
            rows = rng.integers(0, filled, size=max(2 * need, 16))
            rows = rows[self.is_start[rows]][:need]
            picked.append(rows)
            need -= len(rows)
        return np.concatenate(picked)

    def n_step(
        self, rows: np.ndarray, n: int, gamma: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(return, terminated, discount, next row)`` of the ``n``-step transitions starting
        at ``rows``: ``sum_k gamma^k r_{t+k}`` over up to ``n`` steps of the same episode, the
        ``terminated`` flag of the last step taken, ``gamma^m`` for the ``m`` steps taken and
        the row of the observation to bootstrap from. A chain stops early at a terminal step,
        at a truncated episode's end and at an env's in-flight observation (no stored step)."""
        ret = self.reward[rows].astype(np.float32)
        terminated = self.terminated[rows].copy()
        nxt = self.next_row[rows].copy()
        discount = np.full(len(rows), gamma, np.float32)
        alive = ~terminated
        for _ in range(1, n):
            alive &= self.is_start[nxt]  # the next observation starts a stored step
            if not alive.any():
                break
            step = nxt[alive]
            ret[alive] += discount[alive] * self.reward[step]
            terminated[alive] = self.terminated[step]
            nxt[alive] = self.next_row[step]
            discount[alive] *= gamma
            alive &= ~terminated
        return ret, terminated, discount, nxt

    def batch(
        self,
        rows: np.ndarray,
        device: str | torch.device = "cpu",
        n_step: int = 1,
        gamma: float = 0.99,
    ) -> dict[str, Any]:
        """The transitions at ``rows`` as env-encoded tensors: ``observation`` and
        ``next_observation`` dicts (``observation.<key>`` in the stored dtype, e.g. class maps
        as uint8 ids, which the ``uav_*`` preprocessors take as they are), ``action`` (B, A),
        ``reward`` (B,), ``terminated`` (B,) float32. For a CUDA device the host copies are
        pinned and moved without blocking. With ``n_step > 1`` they are :meth:`n_step`
        transitions: ``reward`` is the discounted ``n``-step return, ``next_observation`` the
        observation it bootstraps from, and ``discount`` (B,) its factor ``gamma^m``."""
        to_device = _device_mover(device)
        extra: dict[str, torch.Tensor] = {}
        if n_step > 1:
            reward, terminated, discount, nxt = self.n_step(rows, n_step, gamma)
            extra["discount"] = to_device(torch.from_numpy(discount))
        else:
            reward, terminated, nxt = self.reward[rows], self.terminated[rows], self.next_row[rows]

        def obs_at(index: np.ndarray) -> dict[str, torch.Tensor]:
            return {
                OBS_PREFIX + key: to_device(torch.from_numpy(store[index]))
                for key, store in self.obs.items()
            }

        return {
            "observation": obs_at(rows),
            "next_observation": obs_at(nxt),
            "action": to_device(torch.from_numpy(self.action[rows])),
            "reward": to_device(torch.from_numpy(reward)),
            "terminated": to_device(torch.from_numpy(terminated.astype(np.float32))),
            **extra,
        }

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        device: str | torch.device = "cpu",
        n_step: int = 1,
        gamma: float = 0.99,
    ) -> dict[str, Any]:
        """A uniform batch of transitions (:meth:`batch` of :meth:`sample_rows`)."""
        return self.batch(self.sample_rows(batch_size, rng), device, n_step, gamma)

    @property
    def nbytes(self) -> int:
        """Memory held by the stored arrays."""
        arrays = [*self.obs.values(), self.action, self.reward, self.terminated, self.next_row]
        return sum(a.nbytes for a in arrays) + self.is_start.nbytes

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> None:
        """Write the buffer (filled part only) to ``path`` (``.npz``, uncompressed)."""
        filled = self.rows
        arrays = {f"obs/{k}": v[:filled] for k, v in self.obs.items()}
        arrays |= {
            "action": self.action[:filled],
            "reward": self.reward[:filled],
            "terminated": self.terminated[:filled],
            "next_row": self.next_row[:filled],
            "is_start": self.is_start[:filled],
            "state": np.array([self.capacity, self._cursor, self._rows_written, self.num_envs]),
            "pending": self._pending,
        }
        np.savez(path, **arrays)

    def load(self, path: str | Path) -> None:
        """Restore what :meth:`save` wrote (same capacity, keys and env count)."""
        with np.load(path) as data:
            capacity, cursor, rows_written, num_envs = (int(v) for v in data["state"])
            if capacity != self.capacity or num_envs != self.num_envs:
                raise ValueError(
                    f"{path}: buffer of capacity {capacity} for {num_envs} envs, expected "
                    f"{self.capacity} for {self.num_envs}"
                )
            saved_keys = {k.removeprefix("obs/") for k in data.files if k.startswith("obs/")}
            if saved_keys != set(self.obs):
                raise ValueError(
                    f"{path}: observation keys {sorted(saved_keys)}, expected {sorted(self.obs)}"
                )
            filled = len(data["action"])
            for key, store in self.obs.items():
                store[:filled] = data[f"obs/{key}"]
            self.action[:filled] = data["action"]
            self.reward[:filled] = data["reward"]
            self.terminated[:filled] = data["terminated"]
            self.next_row[:filled] = data["next_row"]
            self.is_start[:filled] = data["is_start"]
            self._cursor, self._rows_written = cursor, rows_written
            self._pending[:] = data["pending"]

    def map_observations(
        self,
        observation_space: spaces.Dict,
        transform: Any,
        chunk: int = 1024,
    ) -> ReplayBuffer:
        """A copy whose stored observations are ``transform(observations)`` (a dict of arrays
        for a chunk of rows -> arrays of ``observation_space``), with the same transitions,
        links and state; e.g. raw observations -> a frozen encoder's features."""
        copy = ReplayBuffer(self.capacity, observation_space, self.action.shape[1], self.num_envs)
        filled = self.rows
        for start in range(0, filled, chunk):
            part = transform({k: v[start : start + chunk] for k, v in self.obs.items()})
            for key, store in copy.obs.items():
                store[start : start + chunk] = part[key]
        for name in ("action", "reward", "terminated", "next_row", "is_start"):
            getattr(copy, name)[:filled] = getattr(self, name)[:filled]
        copy._cursor, copy._rows_written = self._cursor, self._rows_written
        copy._pending[:] = self._pending
        return copy

    def forget_pending(self) -> None:
        """Drop the envs' in-flight observations (before restarting from new resets)."""
        self._pending[:] = -1
