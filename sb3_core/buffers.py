"""A replay buffer of fixed-length sequences that stores every observation once.

SB3's ``ReplayBuffer`` keeps ``observations`` and ``next_observations`` (twice the frame memory) and samples single
transitions. CoRe trains on ``N`` sequences of ``T`` consecutive steps, so :class:`SequenceReplayBuffer` keeps one
uint8 frame per step, laid out ``(steps, n_envs, ...)`` as SB3 does, and reads the next observation of step ``t``
from step ``t + 1`` of the same env column. The final observation of an episode is therefore never stored:

* a **terminated** last step is still a full transition (its target is the reward alone, no bootstrap);
* a **truncated** (time-limit) last step has no next frame, so it is masked out of the critic loss rather than
  treated as terminal (one transition per episode; DMC episodes always end this way).
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.type_aliases import DictReplayBufferSamples, ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class SequenceSamples(NamedTuple):
    """A batch of ``N`` sequences of ``T`` steps, all tensors on the buffer's device, batch-major ``(N, T, ...)``.

    ``observations[:, t]`` is the frame before ``actions[:, t]``; ``rewards[:, t]`` follows that action.
    ``transition_mask[:, t]`` is 1 where ``(o_t, a_t, r_t, o_{t+1})`` is usable for TD learning: every step but the
    last, whose next frame is outside the window, unless that last step terminated the episode.
    """

    observations: th.Tensor | dict[str, th.Tensor]
    actions: th.Tensor
    rewards: th.Tensor
    terminated: th.Tensor
    truncated: th.Tensor
    transition_mask: th.Tensor


class SequenceReplayBuffer(ReplayBuffer):
    """Replay buffer for recurrent off-policy learning: frames stored once, sampling of whole sequences.

    Sampled windows of ``sequence_length`` steps never cross an episode boundary (an episode start, or a step
    after which the episode ended) nor the write pointer (the seam between the newest and oldest data). Episodes
    shorter than ``sequence_length`` are stored but never sampled.

    :param buffer_size: maximum number of steps (over all envs), like SB3's ``ReplayBuffer``.
    :param observation_space: observation space (an image ``Box``, or a ``Dict`` of images and vectors).
    :param action_space: action space.
    :param device: device the sampled tensors are put on.
    :param n_envs: number of parallel environments.
    :param optimize_memory_usage: accepted for SB3's constructor call and ignored: frames are always stored once.
    :param handle_timeout_termination: read ``info["TimeLimit.truncated"]`` to tell time-limit ends (masked) from
        true terminations (not bootstrapped). With ``False`` every episode end counts as a termination.
    :param sequence_length: default window length of :meth:`sample_sequences`.
    :param distinct_episodes: draw the windows of a batch from distinct episodes whenever at least that many
        episodes hold a window (the authors' ``SequenceReplayBuffer.sample``: episode first, then a uniform start),
        so no frame appears twice in a batch, where equation 1 would make it a negative of itself. Fewer episodes
        are drawn with replacement. ``False`` samples uniformly (with replacement) among all valid windows.
    """

    # ReplayBuffer's is one array; a Dict space keeps one per key (SB3's DictReplayBuffer overrides it the same way).
    observations: np.ndarray | dict[str, np.ndarray]  # type: ignore[assignment]

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        sequence_length: int = 32,
        distinct_episodes: bool = True,
    ):
        # Deliberately skip ReplayBuffer.__init__: it would allocate next_observations as well.
        super(ReplayBuffer, self).__init__(buffer_size, observation_space, action_space, device, n_envs=n_envs)
        self.buffer_size = max(buffer_size // n_envs, 1)
        self.optimize_memory_usage = False
        self.handle_timeout_termination = handle_timeout_termination
        self.sequence_length = sequence_length
        self.distinct_episodes = distinct_episodes

        rows = (self.buffer_size, self.n_envs)
        if isinstance(observation_space, spaces.Dict):
            shapes = get_obs_shape(observation_space)
            assert isinstance(shapes, dict)  # a Dict space has one shape per key
            self.observations = {
                key: np.zeros((*rows, *shapes[key]), dtype=space.dtype)
                for key, space in observation_space.spaces.items()
            }
        else:
            self.observations = np.zeros((*rows, *self.obs_shape), dtype=observation_space.dtype)
        self.actions = np.zeros((*rows, get_action_dim(action_space)), dtype=np.float32)
        self.rewards = np.zeros(rows, dtype=np.float32)
        self.episode_starts = np.zeros(rows, dtype=bool)
        self.terminated = np.zeros(rows, dtype=bool)
        self.truncated = np.zeros(rows, dtype=bool)
        # Whether the next add() for each env opens an episode (true at the very start).
        self._next_is_first = np.ones(n_envs, dtype=bool)
        self._valid_cache: tuple[tuple[int, bool, int], np.ndarray, np.ndarray] | None = None

    # ----------------------------------------------------------------------------------------------- memory
    @property
    def frame_nbytes(self) -> int:
        """Bytes of the observation storage alone (the raw frames)."""
        if isinstance(self.observations, dict):
            return int(sum(array.nbytes for array in self.observations.values()))
        return int(self.observations.nbytes)

    @property
    def nbytes(self) -> int:
        """Bytes of all storage at capacity (numpy allocates lazily, so resident memory grows as it fills)."""
        extras = (self.actions, self.rewards, self.episode_starts, self.terminated, self.truncated)
        return self.frame_nbytes + int(sum(array.nbytes for array in extras))

    def memory_summary(self) -> str:
        """One line with the expected memory at capacity, and a warning when it exceeds the available RAM."""
        total = self.nbytes
        line = (
            f"SequenceReplayBuffer: {self.buffer_size * self.n_envs:,} steps, {self.frame_nbytes / 2**30:.2f} GiB of "
            f"observations + {(total - self.frame_nbytes) / 2**20:.1f} MiB of actions/rewards/flags "
            f"= {total / 2**30:.2f} GiB at capacity ({total / max(self.frame_nbytes, 1):.3f}x the raw frames)"
        )
        available = _available_memory()
        if available is not None and total > available:
            line += f"; WARNING: only {available / 2**30:.2f} GiB of RAM is available"
        return line

    # ----------------------------------------------------------------------------------------------- pickling
    #: The per-step arrays, ``(buffer_size, n_envs, ...)``: pickled up to the write pointer while the buffer fills.
    _STEP_ARRAYS = ("observations", "actions", "rewards", "episode_starts", "terminated", "truncated")

    def __getstate__(self) -> dict[str, Any]:
        """Pickle only the filled rows until the buffer wraps: a checkpoint early in a run is as large as its data,
        not as the buffer's capacity."""
        state = dict(self.__dict__)
        state["_valid_cache"] = None  # derived from the flags, rebuilt on the first sample
        if not self.full:
            for name in self._STEP_ARRAYS:
                value = state[name]
                if isinstance(value, dict):
                    state[name] = {key: array[: self.pos] for key, array in value.items()}
                else:
                    state[name] = value[: self.pos]
            state["_filled_rows_only"] = True
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a buffer pickled by :meth:`__getstate__` at its full capacity (a full buffer is pickled whole)."""
        if state.pop("_filled_rows_only", False):
            rows = state["buffer_size"]
            for name in self._STEP_ARRAYS:
                state[name] = _at_capacity(state[name], rows)
        self.__dict__.update(state)

    # ----------------------------------------------------------------------------------------------- writing
    def add(
        self,
        obs: np.ndarray | dict[str, np.ndarray],
        next_obs: np.ndarray | dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one vectorised step. ``next_obs`` is ignored: it is the next step's ``obs`` (or not kept, at an end).

        :param obs: observations before the action, ``(n_envs, ...)``.
        :param next_obs: unused (accepted for SB3's call).
        :param action: actions scaled to [-1, 1], ``(n_envs, action_dim)``.
        :param reward: rewards, ``(n_envs,)``.
        :param done: ``terminated or truncated`` per env.
        :param infos: per-env info dicts; ``"TimeLimit.truncated"`` marks time-limit ends.
        """
        del next_obs
        if isinstance(self.observations, dict):
            for key, array in self.observations.items():
                array[self.pos] = np.asarray(obs[key]).reshape(array.shape[1:])
        else:
            self.observations[self.pos] = np.asarray(obs).reshape(self.observations.shape[1:])
        self.actions[self.pos] = np.asarray(action).reshape(self.actions.shape[1:])
        self.rewards[self.pos] = np.asarray(reward).reshape(self.n_envs)
        done = np.asarray(done, dtype=bool).reshape(self.n_envs)
        if self.handle_timeout_termination:
            timeout = np.array([info.get("TimeLimit.truncated", False) for info in infos], dtype=bool)
        else:
            timeout = np.zeros(self.n_envs, dtype=bool)
        self.episode_starts[self.pos] = self._next_is_first
        self.terminated[self.pos] = done & ~timeout
        self.truncated[self.pos] = done & timeout
        self._next_is_first = done.copy()
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0
        self._valid_cache = None

    def truncate_last_steps(self) -> None:
        """Close the episodes in progress (as time-limit ends), e.g. before a resumed ``learn`` resets the envs.

        Without this, the first step after the reset would be joined to the interrupted episode.
        """
        if self.size() == 0:
            return
        last = (self.pos - 1) % self.buffer_size
        open_envs = ~(self.terminated[last] | self.truncated[last])
        self.truncated[last] |= open_envs
        self._next_is_first[:] = True
        self._valid_cache = None

    @property
    def dones(self) -> np.ndarray:  # type: ignore[override]  # ReplayBuffer's attribute, derived (read-only) here
        """``terminated | truncated`` per step (read-only view for code that expects SB3's attribute)."""
        return self.terminated | self.truncated

    def reset(self) -> None:
        super().reset()
        self._next_is_first[:] = True
        self._valid_cache = None

    # ----------------------------------------------------------------------------------------------- sampling
    def valid_starts(self, sequence_length: int | None = None) -> np.ndarray:
        """All ``(row, env)`` pairs where a window of ``sequence_length`` steps may start, as a ``(K, 2)`` array.

        A window is valid when its steps were written contiguously (it does not wrap over the write pointer) and
        no episode boundary lies between two of its steps.
        """
        return self._valid_windows(sequence_length or self.sequence_length)[0]

    def _valid_windows(self, length: int) -> tuple[np.ndarray, np.ndarray]:
        """The valid starts and, for each, an id of the episode it lies in (unique over envs)."""
        key = (self.pos, self.full, length)
        if self._valid_cache is not None and self._valid_cache[0] == key:
            return self._valid_cache[1], self._valid_cache[2]
        n_stored = self.size()
        oldest = self.pos if self.full else 0
        if n_stored < length:
            starts, episodes = np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
        else:
            order = (oldest + np.arange(n_stored)) % self.buffer_size  # storage rows, oldest first
            ended = self.terminated[order] | self.truncated[order]
            # boundary[k] is true when steps k and k+1 (in time order) belong to different episodes.
            boundary = ended[:-1] | self.episode_starts[order[1:]]
            crossings = np.concatenate([np.zeros((1, self.n_envs), dtype=np.int64), np.cumsum(boundary, axis=0)])
            n_windows = n_stored - length + 1
            inside = crossings[length - 1 : length - 1 + n_windows] - crossings[:n_windows]
            offset, env = np.nonzero(inside == 0)
            starts = np.stack([order[offset], env], axis=1).astype(np.int64)
            # The k-th episode of column env has id env + n_envs * k: distinct over the whole buffer.
            episodes = (env + self.n_envs * crossings[offset, env]).astype(np.int64)
        self._valid_cache = (key, starts, episodes)
        return starts, episodes

    def sample_sequences(
        self, n_sequences: int, sequence_length: int | None = None, env: VecNormalize | None = None
    ) -> SequenceSamples:
        """Sample ``n_sequences`` windows: from distinct episodes (``distinct_episodes``, the default) or uniformly
        with replacement among all valid ones.

        :param n_sequences: number of sequences ``N``.
        :param sequence_length: window length ``T`` (default: the buffer's ``sequence_length``).
        :param env: unused; VecNormalize does not apply to pixel observations.
        """
        del env
        length = sequence_length or self.sequence_length
        starts, episodes = self._valid_windows(length)
        if len(starts) == 0:
            raise RuntimeError(
                f"No window of {length} consecutive steps inside one episode is stored yet ({self.size()} steps). "
                "Collect more data first (learning_starts), or use a shorter sequence_length than the episodes."
            )
        if self.distinct_episodes:
            chosen = starts[_sample_by_episode(episodes, n_sequences)]
        else:
            chosen = starts[np.random.randint(0, len(starts), size=n_sequences)]
        rows = (chosen[:, :1] + np.arange(length)) % self.buffer_size  # (N, T)
        envs = chosen[:, 1:]  # (N, 1), broadcast over time
        if isinstance(self.observations, dict):
            observations: th.Tensor | dict[str, th.Tensor] = {
                key: self.to_torch(array[rows, envs], copy=False) for key, array in self.observations.items()
            }
        else:
            observations = self.to_torch(self.observations[rows, envs], copy=False)
        terminated = self.terminated[rows, envs]
        mask = np.ones_like(terminated, dtype=np.float32)
        mask[:, -1] = terminated[:, -1]
        return SequenceSamples(
            observations=observations,
            actions=self.to_torch(self.actions[rows, envs], copy=False),
            rewards=self.to_torch(self.rewards[rows, envs], copy=False),
            terminated=self.to_torch(terminated.astype(np.float32), copy=False),
            truncated=self.to_torch(self.truncated[rows, envs].astype(np.float32), copy=False),
            transition_mask=self.to_torch(mask, copy=False),
        )

    def transition_rows(self) -> np.ndarray:
        """Every stored step that is a usable single transition, as ``(row, env)`` pairs ``(K, 2)``: each step
        whose next frame is the next step of the same episode, and each terminated last step (it needs no next
        frame). Truncated last steps are left out: their next frame was never stored."""
        inside = self._valid_windows(2)[0]
        terminal = np.argwhere(self.terminated[: self.size()])
        return np.concatenate([inside, terminal.astype(np.int64)]) if len(terminal) else inside

    def sample(  # type: ignore[override]  # may return DictReplayBufferSamples: one class serves both spaces
        self, batch_size: int, env: VecNormalize | None = None
    ) -> ReplayBufferSamples | DictReplayBufferSamples:
        """SB3's single-transition sampling, for code written against ``ReplayBuffer``: ``batch_size`` transitions
        drawn uniformly with replacement from :meth:`transition_rows`. CoReSAC itself trains on
        :meth:`sample_sequences`.

        :param batch_size: number of transitions.
        :param env: unused; VecNormalize does not apply to pixel observations.
        :return: ``observations``, ``actions``, ``next_observations``, ``dones`` (1 only for a terminated step,
            whose next observation is a copy of its own and never bootstrapped from) and ``rewards``.
        """
        candidates = self.transition_rows()
        if len(candidates) == 0:
            raise RuntimeError(f"No transition is stored yet ({self.size()} steps): collect more data first.")
        return self._get_samples(candidates[np.random.randint(0, len(candidates), size=batch_size)], env)

    def _get_samples(  # type: ignore[override]  # as sample(); and batch_inds are (row, env) pairs, not rows
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> ReplayBufferSamples | DictReplayBufferSamples:
        """The transitions at ``(row, env)`` pairs ``batch_inds`` ``(B, 2)`` (SB3's takes rows and draws envs; here
        the env is part of the index, since not every step of every env is a transition)."""
        del env
        rows, envs = batch_inds[:, 0], batch_inds[:, 1]
        terminated = self.terminated[rows, envs]
        # A terminated step's next frame is not stored and is never bootstrapped from: its own frame stands in.
        next_rows = np.where(terminated, rows, (rows + 1) % self.buffer_size)

        actions = self.to_torch(self.actions[rows, envs])
        dones = self.to_torch(terminated.astype(np.float32)[:, None])
        rewards = self.to_torch(self.rewards[rows, envs][:, None])
        if isinstance(self.observations, dict):
            observations = self.observations
            return DictReplayBufferSamples(
                observations={key: self.to_torch(array[rows, envs]) for key, array in observations.items()},
                actions=actions,
                next_observations={key: self.to_torch(array[next_rows, envs]) for key, array in observations.items()},
                dones=dones,
                rewards=rewards,
            )
        return ReplayBufferSamples(
            observations=self.to_torch(self.observations[rows, envs]),
            actions=actions,
            next_observations=self.to_torch(self.observations[next_rows, envs]),
            dones=dones,
            rewards=rewards,
        )


def _sample_by_episode(episodes: np.ndarray, n_sequences: int) -> np.ndarray:
    """Indices into ``episodes`` (one episode id per window): episodes drawn uniformly, without replacement when
    there are at least ``n_sequences`` of them, then one window uniformly within each."""
    order = np.argsort(episodes, kind="stable")
    _, first, counts = np.unique(episodes[order], return_index=True, return_counts=True)
    picked = np.random.choice(len(first), size=n_sequences, replace=n_sequences > len(first))
    within = (np.random.random(n_sequences) * counts[picked]).astype(np.int64)
    return order[first[picked] + within]


def _at_capacity(filled: np.ndarray | dict[str, np.ndarray], rows: int) -> np.ndarray | dict[str, np.ndarray]:
    """``filled`` (the first rows of a step array, or a dict of them) copied into zeros of ``rows`` rows."""
    if isinstance(filled, dict):
        return {key: _array_at_capacity(array, rows) for key, array in filled.items()}
    return _array_at_capacity(filled, rows)


def _array_at_capacity(filled: np.ndarray, rows: int) -> np.ndarray:
    full = np.zeros((rows, *filled.shape[1:]), dtype=filled.dtype)
    full[: len(filled)] = filled
    return full


def _available_memory() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
