"""A native vector environment: N copies of UAV-MEC stepped in one call."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mecbench import _core
from mecbench.env import UavMecEnv


class UavMecVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~mecbench.UavMecEnv` on one cell's map, stepped by one
    call into the Rust simulator, which writes into preallocated numpy arrays (no Python loop
    over copies).

    Options are the single environment's keyword arguments. Autoreset is Gymnasium's
    ``AutoresetMode.SAME_STEP`` (as the harness's training ``VecEnv``): a copy whose episode
    ends is reset in the same step; ``obs`` shows the new episode, and ``info["final_obs"]`` and
    ``info["final_info"]`` (with ``f1``, ``f2``, the energy parts and task counts), masked by
    ``info["_final_obs"]`` and ``info["_final_info"]``, hold the episode that ended.

    Seeds: ``reset(seed=s)`` puts every copy on the map of cell seed ``s`` and runs the
    episodes of the harness's single-policy training ``VecEnv`` of that cell (copies take the
    reset counter's next value ``k`` in copy order, then in step order; episode seed
    ``derive_seed(derive_seed(s, "train", 0), "train-episode", k)``).

    With ``copy=False`` the arrays returned are the preallocated buffers themselves, which the
    next ``step`` overwrites (as EnvPool and PufferLib do); ``copy=True`` (the default, as
    Gymnasium's ``SyncVectorEnv``) returns copies.

    ``threads`` is how many threads a step runs on, the calling one included, with the GIL
    released (one by default; at most one per 16 copies is used). The copies are split into
    fixed jobs of 16 and the episodes that end are reset in copy order afterwards, so every
    number is the same whatever the thread count. More threads pay where cores are free; on a
    machine with more runnable processes than cores a step waits for its helpers to be
    scheduled, and one thread is faster (docs/studies/python-package.md).
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self, num_envs: int, copy: bool = True, threads: int = 1, **options: Any
    ):
        self._options = dict(options)
        self._vec = _core.VectorSimulator(num_envs, threads, **options)
        single = UavMecEnv(**options)
        self.num_envs = int(num_envs)
        self.copy = copy
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.reward_space = single.reward_space
        self.reward_dim = 2
        self.render_mode = None
        self.cell_seed: int | None = None
        (self._obs, self._rewards, self._terms, self._truncs, self._final_obs) = self._vec.buffers()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Resets every copy (see the class's documentation for the seeds)."""
        if isinstance(seed, (list, tuple)):
            raise ValueError("mecbench: the copies share one cell: give one seed")
        self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        if seed is not None:
            self.cell_seed = int(seed)
        elif self.cell_seed is None:
            self.cell_seed = int(self._np_random.integers(0, 2**63))
        self._vec.reset(self.cell_seed)
        return (self._obs.copy() if self.copy else self._obs), {}

    def step(self, actions):
        """Steps every copy: ``(obs, rewards, terminated, truncated, info)``, rewards (N, 2)."""
        if not isinstance(actions, np.ndarray) or actions.dtype not in (np.float32, np.float64):
            actions = np.asarray(actions, dtype=np.float64)
        ended = self._vec.step(actions)
        info: dict[str, Any] = {}
        if ended:
            mask = self._terms.copy()
            info["final_obs"] = self._final_obs.copy()
            info["_final_obs"] = mask
            final = {}
            for k, v in self._vec.final_info().items():
                final[k] = v
                final["_" + k] = mask.copy()
            info["final_info"] = final
            info["_final_info"] = mask.copy()
        if self.copy:
            return (
                self._obs.copy(),
                self._rewards.copy(),
                self._terms.copy(),
                self._truncs.copy(),
                info,
            )
        return self._obs, self._rewards, self._terms, self._truncs, info

    @property
    def threads(self) -> int:
        """Threads a step runs on (the calling one included)."""
        return self._vec.threads

    @property
    def resets(self) -> int:
        """Episodes begun since the last ``reset`` (the training stream's counter)."""
        return self._vec.resets

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release: the copies live in this process."""
