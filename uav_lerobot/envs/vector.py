"""A batched vector env: groups of :class:`ExploreEnv` stepped in parallel via shared memory.

One env step costs ~0.2 ms here, about what a pipe round trip plus pickling an info dict costs,
so gymnasium's ``AsyncVectorEnv`` (one env per process, everything pickled) spends as much time
talking as stepping. Here the envs are split into contiguous groups: this process steps the
first group itself and each of ``num_workers`` worker processes steps one of the others.

- Everything a step returns that has a fixed shape lives in one shared-memory *step table*: the
  actions, the observations, rewards, flags and the numeric info entries (coverage, time, pose,
  reward terms, ...). Only what an episode end produces (its final observation and info) and
  non-numeric info entries that changed (the scene name, sent once and cached) are pickled.
- A step is handed over through a shared sequence counter that the workers spin on, not through
  a pipe: on this VM waking a process that blocked on a pipe costs more than the step itself.
  A worker that has seen no step for ``spin_s`` seconds sleeps on its pipe instead (so it does
  not steal a core from, e.g., gradient updates) and is woken with a message.

- The lock-step waits for the slowest process, and a reset costs ~1.5 steps, so whichever
  process resets makes the other wait. Each env therefore has a spare twin that is reset ahead,
  in idle time (a worker between steps, this process while it waits for the workers), to the
  episode the env's next autoreset would start; at the episode end the two are swapped. The
  spare gets the env's generator state, so the episode is the same one, bit for bit (envs whose
  steps draw random numbers, i.e. with sensor noise, reset in place instead).

Autoreset follows gymnasium's ``SAME_STEP`` mode: when an episode ends, the returned observation
is the next episode's first one and ``infos["final_obs"]`` / ``infos["final_info"]`` hold the last
one (what LeRobot's eval and off-policy RL expect). Infos are batched exactly like gymnasium's
``VectorEnv._add_info``: one array per key plus a ``_key`` mask of the envs that reported it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
import traceback
from collections import deque
from collections.abc import Callable, Generator, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_lerobot.envs.explore_env import ExploreEnv

#: A wrapper applied to every sub-env (picklable: a class or a ``functools.partial`` of one).
Wrapper = Callable[[gym.Env], gym.Env]

_SCALARS = (bool, int, float)
# Thread pools that would oversubscribe the cores when every worker starts its own.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _split(num_envs: int, num_workers: int) -> list[range]:
    bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
    return [range(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def _is_numeric(value: Any) -> bool:
    return type(value) in _SCALARS or isinstance(value, np.number | np.ndarray)


def _stack_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Batch per-env info dicts the way gymnasium's ``VectorEnv._add_info`` does, in one pass.

    Each key becomes an array over envs (numeric scalars and arrays keep their dtype, anything
    else is an object array) with a boolean ``_key`` mask of the envs that reported it.
    """
    n = len(infos)
    keys: dict[str, None] = {}
    for info in infos:
        keys.update(dict.fromkeys(info))
    out: dict[str, Any] = {}
    for key in keys:
        present = [i for i, info in enumerate(infos) if key in info]
        sample = infos[present[0]][key]
        if type(sample) in _SCALARS or isinstance(sample, np.number):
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


@dataclass(frozen=True)
class StepTable:
    """Layout of the shared step table: name -> (shape per env, dtype) and the numeric info keys."""

    fields: dict[str, tuple[tuple[int, ...], str]]
    obs_keys: tuple[str, ...]
    info_keys: tuple[str, ...]

    @classmethod
    def probe(cls, env: gym.Env) -> StepTable:
        """Derive the layout from one reset and one step of ``env`` (which is then reset again)."""
        _, reset_info = env.reset(seed=0)
        step_info = env.step(np.zeros(env.action_space.shape, env.action_space.dtype))[4]
        fields: dict[str, tuple[tuple[int, ...], str]] = {
            "action": (env.action_space.shape, env.action_space.dtype.str),
            "reward": ((), np.dtype(np.float64).str),
            "terminated": ((), np.dtype(np.bool_).str),
            "truncated": ((), np.dtype(np.bool_).str),
        }
        obs_keys = tuple(env.observation_space.spaces)
        for key, sub in env.observation_space.spaces.items():
            fields[f"obs/{key}"] = (sub.shape, sub.dtype.str)
        info_keys = []
        for key, value in {**reset_info, **step_info}.items():
            if _is_numeric(value):
                dtype = value.dtype if isinstance(value, np.ndarray | np.number) else type(value)
                fields[f"info/{key}"] = (np.shape(value), np.dtype(dtype).str)
                info_keys.append(key)
        fields["info_present"] = ((len(info_keys),), np.dtype(np.bool_).str)
        return cls(fields, obs_keys, tuple(info_keys))

    def allocate(
        self, num_envs: int, names: dict[str, str] | None = None, shared: bool = True
    ) -> tuple[dict[str, np.ndarray], list[SharedMemory]]:
        """Arrays ``(num_envs, *shape)`` per field: new shared blocks, the named ones, or plain."""
        arrays, blocks = {}, []
        for name, (shape, dtype) in self.fields.items():
            full = (num_envs, *shape)
            if not shared:
                arrays[name] = np.zeros(full, dtype)
                continue
            nbytes = max(int(np.prod(full)) * np.dtype(dtype).itemsize, 1)
            block = (
                SharedMemory(create=True, size=nbytes)
                if names is None
                else SharedMemory(name=names[name])
            )
            blocks.append(block)
            arrays[name] = np.ndarray(full, dtype=dtype, buffer=block.buf)
        return arrays, blocks


def make_env(env_kwargs: dict[str, Any], wrappers: Sequence[Wrapper] = ()) -> gym.Env:
    """An :class:`ExploreEnv` of ``env_kwargs`` inside ``wrappers`` (the first innermost). A
    wrapper that the spare resets must see defines ``reset_in_stages`` (the shield's does)."""
    env: gym.Env = ExploreEnv(**env_kwargs)
    for wrap in wrappers:
        env = wrap(env)
    return env


def _copy_rng(source: gym.Env, target: gym.Env) -> None:
    """Give ``target``'s env a generator in the exact state of ``source``'s (and its seed
    label)."""
    source, target = source.unwrapped, target.unwrapped
    rng = np.random.Generator(type(source.np_random.bit_generator)())
    rng.bit_generator.state = source.np_random.bit_generator.state
    target._np_random, target._np_random_seed = rng, source.np_random_seed


def _call(env: gym.Env, name: str, args: tuple[Any, ...]) -> Any:
    attribute = env.get_wrapper_attr(name)
    return attribute(*args) if callable(attribute) else attribute


class EnvGroup:
    """Envs ``indices`` of a vector env, writing their results into the step table ``arrays``.

    Runs inside a worker process, or in the main process. Non-numeric info entries are reported
    only when they differ from what was last reported.

    With ``prepare_resets``, each env has a spare twin that :meth:`prepare_stage` resets, in
    idle time, to the episode the env's next autoreset would start (same generator state, so
    the same spawn, bit for bit). When the episode ends, :meth:`step` swaps the two instead of
    resetting: a reset (~0.4 ms, 2 steps) no longer holds up the other processes in the
    lock-step. The spare reset runs one stage (:meth:`ExploreEnv.reset_in_stages`, at most
    ~0.2 ms) per call, so idle time that ends mid-reset is overrun by a stage, not a reset.
    Only for envs whose steps draw no random numbers (no sensor noise).
    """

    def __init__(
        self,
        indices: range,
        env_kwargs: dict[str, Any],
        table: StepTable,
        arrays: dict[str, np.ndarray],
        prepare_resets: bool = False,
        wrappers: Sequence[Wrapper] = (),
    ):
        self.indices = indices
        self.envs = [make_env(env_kwargs, wrappers) for _ in indices]
        prepare_resets = prepare_resets and not any(
            e.unwrapped.step_draws_random for e in self.envs
        )
        self.spares = [make_env(env_kwargs, wrappers) for _ in indices] if prepare_resets else None
        self._ready: list[tuple[dict, dict] | None] = [None] * len(indices)
        self._pending: deque[int] = deque()
        self._preparing: tuple[int, Generator[None, None, tuple[dict, dict]]] | None = None
        self.table = table
        self.arrays = arrays
        self._obs_columns = {key: arrays[f"obs/{key}"] for key in table.obs_keys}
        self._info_columns = {
            key: (arrays[f"info/{key}"], k) for k, key in enumerate(table.info_keys)
        }
        self._reported: list[dict[str, Any]] = [{} for _ in indices]

    def _write(
        self, k: int, obs: dict[str, np.ndarray], info: dict[str, Any]
    ) -> dict[str, Any] | None:
        """Write env ``k``'s observation and numeric infos; return its other infos if changed."""
        i, columns = self.indices[k], self._info_columns
        for key, value in obs.items():
            self._obs_columns[key][i] = value
        present = self.arrays["info_present"][i]
        present[:] = False
        extra = {}
        for key, value in info.items():
            column = columns.get(key)
            if column is None:
                extra[key] = value
            else:
                column[0][i] = value
                present[column[1]] = True
        last = self._reported[k]
        unchanged = extra.keys() == last.keys() and all(
            type(v) in (str, *_SCALARS) and type(last[key]) is type(v) and last[key] == v
            for key, v in extra.items()
        )
        if unchanged:
            return None
        self._reported[k] = extra
        return extra

    def reset(
        self, seeds: list[int | None], options: dict[str, Any] | None
    ) -> list[tuple[int, dict]]:
        """Reset every env; return the (env index, other infos) that changed."""
        changed = []
        self._pending.clear()
        self._preparing = None
        for k, env in enumerate(self.envs):
            obs, info = env.reset(seed=seeds[k], options=options)
            self._schedule(k)
            extra = self._write(k, obs, info)
            if extra is not None:
                changed.append((self.indices[k], extra))
        return changed

    def _schedule(self, k: int) -> None:
        """Env ``k`` just started an episode: its spare must be prepared for the next one."""
        if self.spares is not None:
            self._ready[k] = None
            self._pending.append(k)

    def prepare_stage(self) -> bool:
        """Run the next stage of a pending spare's reset; False when none is pending."""
        if self._preparing is None:
            if not self._pending:
                return False
            k = self._pending.popleft()
            _copy_rng(self.envs[k], self.spares[k])
            self._preparing = (k, self.spares[k].reset_in_stages())
        k, stages = self._preparing
        try:
            next(stages)
        except StopIteration as done:
            self._ready[k] = done.value
            self._preparing = None
        return True

    def _finish_preparing(self) -> None:
        """Run the spare reset in progress to its end."""
        while self._preparing is not None:
            self.prepare_stage()

    def _autoreset(self, k: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start env ``k``'s next episode: swap in its prepared spare, else reset it."""
        if self._preparing is not None and self._preparing[0] == k:
            self._finish_preparing()  # the rest of a started spare reset costs less than a reset
        ready = self._ready[k]
        if ready is None:
            if k in self._pending:
                self._pending.remove(k)
            result = self.envs[k].reset()
        else:
            self.envs[k], self.spares[k] = self.spares[k], self.envs[k]
            result = ready
        self._schedule(k)
        return result

    def step(self) -> tuple[list[tuple[int, dict]], list[tuple[int, dict, dict]]]:
        """Step every env with its row of ``arrays["action"]``; autoreset finished episodes.

        Returns the (env index, other infos) that changed and the (env index, final observation,
        final info) of the episodes that ended.
        """
        arrays, changed, finals = self.arrays, [], []
        for k, env in enumerate(self.envs):
            i = self.indices[k]
            obs, reward, terminated, truncated, info = env.step(arrays["action"][i])
            arrays["reward"][i], arrays["terminated"][i], arrays["truncated"][i] = (
                reward,
                terminated,
                truncated,
            )
            if terminated or truncated:
                finals.append((i, obs, info))
                obs, info = self._autoreset(k)
            extra = self._write(k, obs, info)
            if extra is not None:
                changed.append((i, extra))
        return changed, finals

    def call(self, name: str, args: tuple[Any, ...]) -> list[Any]:
        """Call method ``name`` on every env (and spare, which is then prepared again); an
        attribute that is not callable is returned as it is (gymnasium's ``call``)."""
        results = [_call(env, name, args) for env in self.envs]
        if self.spares is not None and callable(self.envs[0].get_wrapper_attr(name)):
            if self._preparing is not None:  # a spare halfway through its reset starts again
                self._pending.appendleft(self._preparing[0])
                self._preparing = None
            for k, spare in enumerate(self.spares):
                _call(spare, name, args)
                if self._ready[k] is not None:
                    self._schedule(k)
        return results

    def close(self) -> None:
        """Close every env."""
        for env in (*self.envs, *(self.spares or ())):
            env.close()


# Control block: word 0 is the step sequence number written by the main process; worker ``w``
# owns words 1 + 3w .. 3 + 3w: the last sequence it finished, whether a pickled reply waits on its
# pipe, and whether it is asleep on the pipe.
_SEQ, _ACK, _REPLY, _ASLEEP = 0, 0, 1, 2
_WAKE_POLL_S = 0.05  # a sleeping worker also looks at the counter this often (a safety net)


@dataclass(frozen=True)
class WorkerError:
    """What a worker sends back before it stops on an exception: its traceback."""

    worker: int
    traceback: str


def _control_words(buf: Any, num_workers: int) -> np.ndarray:
    return np.ndarray((1 + 3 * num_workers,), np.int64, buffer=buf)


def _worker(
    conn: Connection,
    worker: int,
    indices: range,
    env_kwargs: dict[str, Any],
    table: StepTable,
    names: dict[str, str],
    num_envs: int,
    spin_s: float,
    wrappers: Sequence[Wrapper],
) -> None:
    """Worker loop: step the envs ``indices`` when the counter moves, answer pipe commands."""
    arrays, blocks = table.allocate(num_envs, names)
    control_block = SharedMemory(name=names["control"])
    control = _control_words(control_block.buf, (len(control_block.buf) // 8 - 1) // 3)
    mine = control[1 + 3 * worker : 4 + 3 * worker]
    group: EnvGroup | None = None
    try:
        group = EnvGroup(indices, env_kwargs, table, arrays, True, wrappers)
        done = int(control[_SEQ])
        while True:
            while control[_SEQ] == done and group.prepare_stage():
                pass
            idle_since = time.perf_counter()
            while control[_SEQ] == done and time.perf_counter() - idle_since < spin_s:
                pass
            if control[_SEQ] != done:
                changed, finals = group.step()
                if changed or finals:
                    conn.send((changed, finals))
                    mine[_REPLY] = 1
                done = int(control[_SEQ])
                mine[_ACK] = done
                continue
            mine[_ASLEEP] = 1
            while control[_SEQ] == done and not conn.poll(_WAKE_POLL_S):
                pass
            mine[_ASLEEP] = 0
            if control[_SEQ] != done:
                continue
            cmd, payload = conn.recv()
            if cmd == "wake":
                continue
            if cmd == "close":
                conn.send(None)
                return
            try:
                if cmd == "reset":
                    reply = group.reset(*payload)
                elif cmd == "render":
                    reply = [env.render() for env in group.envs]
                else:
                    reply = group.call(*payload)
            except Exception:  # a failed command leaves the envs usable: report it, go on
                reply = WorkerError(worker, traceback.format_exc())
            conn.send(reply)
    except (KeyboardInterrupt, EOFError):
        return
    except Exception:  # a failed step or spare reset: report it, then stop
        with suppress(OSError, ValueError):
            conn.send(WorkerError(worker, traceback.format_exc()))
        mine[_REPLY] = 1
        mine[_ACK] = control[_SEQ]  # release a main process waiting on this step
    finally:
        if group is not None:
            group.close()
        del arrays, control, mine
        for block in (*blocks, control_block):
            block.close()


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Make processes started inside this block use one BLAS/OpenMP thread each."""
    saved = {var: os.environ.get(var) for var in _THREAD_VARS}
    os.environ.update(dict.fromkeys(_THREAD_VARS, "1"))
    try:
        yield
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


class BatchedVectorEnv(VectorEnv):
    """``num_envs`` exploration envs, stepped by this process and ``num_workers`` worker processes.

    Args:
        num_envs: number of sub-envs.
        env_kwargs: keyword arguments of :class:`ExploreEnv`, shared by all sub-envs.
        wrappers: applied to every sub-env, the first innermost (:func:`make_env`).
        num_workers: worker processes besides this one (default 1: this process steps half the
            envs and one worker the other half, i.e. both cores of a 2-core machine); 0 steps all
            envs in this process.
        spin_s: how long an idle worker keeps polling for the next step before it sleeps.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
        num_envs: int,
        env_kwargs: dict[str, Any] | None = None,
        num_workers: int = 1,
        spin_s: float = 0.002,
        wrappers: Sequence[Wrapper] = (),
    ):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if num_workers < 0:
            raise ValueError(f"num_workers must be >= 0, got {num_workers}")
        self.env_kwargs = dict(env_kwargs or {})
        self.wrappers = tuple(wrappers)
        self.num_envs = num_envs
        probe = make_env(self.env_kwargs, self.wrappers)
        self.single_observation_space: spaces.Dict = probe.observation_space
        self.single_action_space = probe.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = self.env_kwargs.get("render_mode")
        self._table = StepTable.probe(probe)
        probe.close()
        self._closed = False
        self._extras: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        self._stacked_extras: dict[str, Any] | None = None  # _stack_infos(_extras), cached
        groups = _split(num_envs, num_workers + 1)
        self._arrays, self._blocks = self._table.allocate(num_envs, shared=len(groups) > 1)
        # This process prepares spares only while it waits for the workers: with none, never.
        self._local = EnvGroup(
            groups[0], self.env_kwargs, self._table, self._arrays, len(groups) > 1, self.wrappers
        )
        self._worker_groups = groups[1:]
        self._conns: list[Connection] = []
        self._procs: list[mp.Process] = []
        self._seq = 0
        if not self._worker_groups:
            self._control = np.zeros(1, np.int64)
            return
        control_block = SharedMemory(create=True, size=8 * (1 + 3 * len(self._worker_groups)))
        self._blocks.append(control_block)
        self._control = _control_words(control_block.buf, len(self._worker_groups))
        self._control[:] = 0
        names = dict(zip(self._table.fields, (b.name for b in self._blocks), strict=False))
        names["control"] = control_block.name
        ctx = mp.get_context("spawn")
        with _single_threaded_children():
            for w, group in enumerate(self._worker_groups):
                parent, child = ctx.Pipe()
                proc = ctx.Process(
                    target=_worker,
                    args=(
                        child,
                        w,
                        group,
                        self.env_kwargs,
                        self._table,
                        names,
                        num_envs,
                        spin_s,
                        self.wrappers,
                    ),
                    daemon=True,
                )
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)

    # ------------------------------------------------------------------ results
    def _observations(self) -> dict[str, np.ndarray]:
        return {key: self._arrays[f"obs/{key}"].copy() for key in self._table.obs_keys}

    def _infos(self) -> dict[str, Any]:
        present = self._arrays["info_present"].T.copy()  # (key, env): one copy for all masks
        reported = present.any(axis=1).tolist()
        infos: dict[str, Any] = {}
        for slot, key in enumerate(self._table.info_keys):
            if reported[slot]:
                infos[key], infos[f"_{key}"] = self._arrays[f"info/{key}"].copy(), present[slot]
        if self._stacked_extras is None:
            self._stacked_extras = _stack_infos(self._extras) if any(self._extras) else {}
        infos.update({key: value.copy() for key, value in self._stacked_extras.items()})
        return infos

    def _finals(self, ended: list[tuple[int, dict, dict]]) -> dict[str, Any]:
        """``final_obs`` (an object array of the ended envs' last observations) and
        ``final_info`` (their last infos, batched), each with its mask, as ``_add_info`` builds
        them one env at a time."""
        final_obs = np.full(self.num_envs, None, dtype=object)
        final_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        for i, obs, info in ended:
            final_obs[i], final_infos[i], mask[i] = obs, info, True
        return {
            "final_obs": final_obs,
            "_final_obs": mask,
            "final_info": _stack_infos(final_infos),
            "_final_info": mask.copy(),
        }

    def _apply(self, changed: list[tuple[int, dict]]) -> None:
        for i, extra in changed:
            self._extras[i] = extra
            self._stacked_extras = None

    def _send(self, w: int, message: Any) -> None:
        """Send worker ``w`` a command; ``RuntimeError`` if it died (a worker that went to sleep
        on its pipe and was killed there leaves a broken pipe, not a missed step)."""
        try:
            self._conns[w].send(message)
        except ConnectionError as e:  # BrokenPipeError among them
            raise self._died(w) from e

    def _recv(self, w: int) -> Any:
        """Worker ``w``'s next message; ``RuntimeError`` (with the worker's traceback) if it
        failed or died."""
        try:
            message = self._conns[w].recv()
        except (EOFError, ConnectionError) as e:
            raise self._died(w) from e
        if isinstance(message, WorkerError):
            raise RuntimeError(f"vector env worker {w} failed:\n{message.traceback}")
        return message

    def _died(self, w: int) -> RuntimeError:
        """The error for worker ``w``'s death, once it is reaped (so its exit code is known)."""
        self._procs[w].join(timeout=1.0)
        return RuntimeError(f"vector env worker {w} died (exit code {self._procs[w].exitcode})")

    def _step_reply(self, w: int) -> Any:
        """Wait for worker ``w`` to finish the current step; its pickled reply, if it sent one."""
        self._wait_for(w)
        words = self._worker_words(w)
        if not words[_REPLY]:
            return None
        words[_REPLY] = 0
        return self._recv(w)

    def _gather(self, local: Callable[[], Any]) -> tuple[Any, list[Any]]:
        """Run ``local()`` here while the workers answer the command just sent to them; return
        its result and theirs. A failure, here or in a worker, is raised once every reply is
        in, so that none is left on a pipe to be mistaken for the next one."""
        error: BaseException | None = None
        result = None
        try:
            result = local()
        except Exception as e:
            error = e
        replies = []
        for w in range(len(self._conns)):
            try:
                replies.append(self._recv(w))
            except RuntimeError as e:
                error = error or e
        if error is not None:
            raise error
        return result, replies

    def _worker_words(self, w: int) -> np.ndarray:
        return self._control[1 + 3 * w : 4 + 3 * w]

    def _wait_for(self, w: int) -> None:
        """Spin until worker ``w`` has finished step ``self._seq``; fail if it died."""
        words, checked = self._worker_words(w), time.perf_counter()
        while words[_ACK] != self._seq:
            if self._local.prepare_stage():
                continue
            if time.perf_counter() - checked > 0.5:
                if not self._procs[w].is_alive():
                    if self._conns[w].poll():
                        self._recv(w)  # raises with the worker's traceback
                    raise self._died(w)
                checked = time.perf_counter()

    # ------------------------------------------------------------------ gym API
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
        for w, group in enumerate(self._worker_groups):
            self._send(w, ("reset", ([seeds[i] for i in group], options)))
        local, replies = self._gather(
            lambda: self._local.reset([seeds[i] for i in self._local.indices], options)
        )
        for changed in (local, *replies):
            self._apply(changed)
        return self._observations(), self._infos()

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with its row of ``actions``; autoreset finished ones (same step)."""
        self._arrays["action"][:] = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        self._seq += 1
        self._control[_SEQ] = self._seq
        for w in range(len(self._conns)):
            if self._worker_words(w)[_ASLEEP]:
                self._send(w, ("wake", None))
        try:
            replies = [self._local.step()]
        finally:  # even when a local env fails, take the workers' replies off their pipes
            worker_replies = [self._step_reply(w) for w in range(len(self._conns))]
        replies += [r for r in worker_replies if r is not None]
        ended = []
        for changed, group_ended in replies:
            ended += group_ended
            self._apply(changed)
        infos = self._infos()
        if ended:
            infos.update(self._finals(ended))
        a = self._arrays
        return (
            self._observations(),
            a["reward"].copy(),
            a["terminated"].copy(),
            a["truncated"].copy(),
            infos,
        )

    def call(self, name: str, *args: Any) -> tuple[Any, ...]:
        """Call method ``name`` on every sub-env and return the results in env order (the
        value itself for an attribute that is not callable, as gymnasium's ``call``)."""
        for w in range(len(self._conns)):
            self._send(w, ("call", (name, args)))
        local, replies = self._gather(lambda: self._local.call(name, args))
        return (*local, *(r for reply in replies for r in reply))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each sub-env's ``render()`` frame."""
        if self.render_mode != "rgb_array":
            return None
        for w in range(len(self._conns)):
            self._send(w, ("render", None))
        local, replies = self._gather(lambda: [env.render() for env in self._local.envs])
        return (*local, *(f for reply in replies for f in reply))

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers and free the shared memory."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (EOFError, OSError):  # the worker is gone already
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        self._arrays, self._control = {}, np.zeros(1, np.int64)
        for block in self._blocks:
            block.close()
            block.unlink()
        self._local.close()
