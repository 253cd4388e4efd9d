"""Per-agent sequence replay fed by many concurrent experience streams (numpy, host side).

Streams
    One agent may play in several concurrent matches, so experience arrives as *streams*: a
    stream is one seat of one match slot (e.g. ``stream_id = 2·slot + side``). Each call to
    :meth:`PopulationReplay.add` carries one environment step for ``M`` distinct streams. A
    stream keeps its pending partial sequence; steps of different streams never mix, even when
    they belong to the same agent. After a step with ``last=True`` the stream's next step starts
    a new episode, possibly for a different agent.

Sequences (layout in :mod:`poem.learner.types`)
    Each episode is cut into sequences of ``T = k + 1`` time steps; consecutive sequences of an
    episode overlap by one step (the last step of one is the first of the next), so every
    transition of the episode lies in exactly one sequence. Sequences never cross an episode
    boundary, hence never mix agents: when an episode ends, its final observation (``next_obs``
    of the ``last`` step; ``mask = False``, no action) is appended and the partial sequence is
    padded with zeros (``mask = False``) to ``T`` steps and stored. ``first[t]`` marks the first
    observation of an episode. A termination is ``discount_t = 0`` (with ``last=True``); a
    truncation (time limit) is ``discount_t = 1`` with ``last=True``: the learner bootstraps from
    the stored final observation and cuts the Retrace trace there.

Storage and sampling
    Each agent has a FIFO ring buffer of ``capacity`` sequences; sampling is uniform with
    replacement over the agent's stored sequences with an explicit ``numpy.random.Generator``.
    Memory per agent (bytes) = ``capacity · (k + 1) · (4 · (D + A + 3) + 2)``: float32
    observation ``D``, action ``A``, log-probability, reward and discount, plus the ``first`` and
    ``mask`` bytes (:meth:`PopulationReplay.bytes_per_agent`). Buffers are allocated with
    ``np.zeros``, so untouched capacity is typically not resident.

Rate limiting
    :meth:`PopulationReplay.updates_due` returns, per agent, how many updates the learner owes it
    to honour ``config.samples_per_insert`` (each update replays ``batch_size · k`` transitions):
    ``floor((n_steps · samples_per_insert − n_replayed) / (batch_size · k))``, where ``n_steps``
    counts the agent's environment steps added once its buffer held ``min_replay_size``
    sequences and ``n_replayed`` the transitions sampled for it since.
"""

from __future__ import annotations

import numpy as np

from poem.learner.config import LearnerConfig
from poem.learner.types import Batch

STATE_DICT_VERSION = 1
_FIELDS = ("obs", "action", "log_prob", "reward", "discount", "first", "mask")


class PopulationReplay:
    """Sequence replay for ``num_agents`` agents fed by concurrent streams (see module docstring).

    Args:
      num_agents: population size ``P``.
      config: supplies ``obs_dim``, ``act_dim``, ``sequence_length`` (k), ``replay_capacity``,
        ``min_replay_size``, ``batch_size`` and ``samples_per_insert``.
      capacity: overrides ``config.replay_capacity`` (sequences per agent).

    Public counters (int64[P], read-only by convention):
      ``steps_inserted``: lifetime environment steps added for each agent — the "frames
      processed for learning" of the PBT eligibility rules (not reset by :meth:`clear`).
      ``sequences_inserted``: lifetime sequences stored for each agent.
    """

    def __init__(self, num_agents: int, config: LearnerConfig, *, capacity: int | None = None):
        if num_agents < 1:
            raise ValueError(f"PopulationReplay: num_agents={num_agents!r}, expected >= 1")
        capacity = config.replay_capacity if capacity is None else int(capacity)
        if capacity < 1:
            raise ValueError(f"PopulationReplay: capacity={capacity!r}, expected >= 1")
        self.num_agents = int(num_agents)
        self.config = config
        self.capacity = capacity
        self.min_size = min(config.min_replay_size, capacity)
        num_steps, obs_dim, act_dim = config.time_steps, config.obs_dim, config.act_dim
        shape = (self.num_agents, capacity, num_steps)
        self._buf = {
            "obs": np.zeros(shape + (obs_dim,), np.float32),
            "action": np.zeros(shape + (act_dim,), np.float32),
            "log_prob": np.zeros(shape, np.float32),
            "reward": np.zeros(shape, np.float32),
            "discount": np.zeros(shape, np.float32),
            "first": np.zeros(shape, bool),
            "mask": np.zeros(shape, bool),
        }
        self._size = np.zeros(self.num_agents, np.int64)
        self._head = np.zeros(self.num_agents, np.int64)
        self.steps_inserted = np.zeros(self.num_agents, np.int64)
        self.sequences_inserted = np.zeros(self.num_agents, np.int64)
        self._rl_steps = np.zeros(self.num_agents, np.int64)
        self._rl_sampled = np.zeros(self.num_agents, np.int64)
        # Pending partial sequences, one row per stream id (grown on demand).
        self._pending = {name: arr[:0, 0].copy() for name, arr in self._buf.items()}
        self._pend_len = np.zeros(0, np.int64)
        self._pend_agent = np.zeros(0, np.int64)
        self._pend_new_episode = np.zeros(0, bool)

    # ----------------------------------------------------------------------------- sizes

    @staticmethod
    def bytes_per_agent(config: LearnerConfig, capacity: int | None = None) -> int:
        """Buffer bytes per agent: ``capacity · (k+1) · (4 · (D + A + 3) + 2)``."""
        capacity = config.replay_capacity if capacity is None else capacity
        per_step = 4 * (config.obs_dim + config.act_dim + 3) + 2
        return int(capacity * config.time_steps * per_step)

    @property
    def nbytes_per_agent(self) -> int:
        """Bytes of the allocated buffers divided by ``P`` (equals :meth:`bytes_per_agent`)."""
        return int(sum(a.nbytes for a in self._buf.values()) // self.num_agents)

    @property
    def sizes(self) -> np.ndarray:
        """int64[P] number of sequences stored per agent."""
        return self._size.copy()

    def size(self, agent: int) -> int:
        """Number of sequences stored for ``agent``."""
        return int(self._size[self._agent_index(agent, "size")])

    @property
    def ready(self) -> np.ndarray:
        """bool[P] agents holding at least ``min_replay_size`` sequences."""
        return self._size >= self.min_size

    # ----------------------------------------------------------------------------- insert

    def add(
        self,
        stream_ids: np.ndarray,
        agent_ids: np.ndarray,
        obs_t: np.ndarray,
        action_t: np.ndarray,
        log_prob_t: np.ndarray,
        reward_t: np.ndarray,
        discount_t: np.ndarray,
        next_obs: np.ndarray,
        last: np.ndarray,
    ) -> None:
        """Adds one environment step for each of ``M`` distinct streams.

        Args:
          stream_ids: int[M] distinct, non-negative stream ids (memory grows with the largest).
          agent_ids: int[M] the agent acting in each stream, in ``[0, P)``; must not change
            within an episode.
          obs_t: f32[M, D] observation o_t on which the action was taken (raw).
          action_t: f32[M, A] the unclipped action a_t (as returned by ``learner.act``).
          log_prob_t: f32[M] behaviour log-density log μ(a_t | o_t).
          reward_t: f32[M] reward r_t for the transition t → t+1.
          discount_t: f32[M] 0 if the episode terminated on this step, else 1 (also on
            truncation).
          next_obs: f32[M, D] o_{t+1}; only read where ``last`` (the episode's final
            observation, kept for bootstrapping); elsewhere the stream's next ``obs_t`` is it.
          last: bool[M] this step ends the stream's episode (termination or truncation).
        """
        cfg = self.config
        stream_ids = _as_int(stream_ids, "stream_ids")
        num = stream_ids.shape[0]
        agent_ids = _as_int(agent_ids, "agent_ids", num)
        obs_t = _as_float(obs_t, "obs_t", (num, cfg.obs_dim))
        action_t = _as_float(action_t, "action_t", (num, cfg.act_dim))
        log_prob_t = _as_float(log_prob_t, "log_prob_t", (num,))
        reward_t = _as_float(reward_t, "reward_t", (num,))
        discount_t = _as_float(discount_t, "discount_t", (num,))
        last = np.asarray(last)
        if last.shape != (num,) or last.dtype != bool:
            raise ValueError(f"add: last must be bool[{num}], got {last.dtype} {last.shape}")
        if num == 0:
            return
        if stream_ids.min() < 0:
            raise ValueError(f"add: stream_ids must be >= 0, got min {stream_ids.min()}")
        if len(np.unique(stream_ids)) != num:
            raise ValueError("add: stream_ids must be distinct within one call (one step each)")
        if agent_ids.min() < 0 or agent_ids.max() >= self.num_agents:
            raise ValueError(
                f"add: agent_ids must lie in [0, {self.num_agents}), got "
                f"[{agent_ids.min()}, {agent_ids.max()}]"
            )
        if ((discount_t < 0) | (discount_t > 1)).any():
            raise ValueError(f"add: discount_t must lie in [0, 1], got {discount_t}")
        terminated_open = (discount_t == 0) & ~last
        if terminated_open.any():
            raise ValueError(
                "add: discount_t == 0 (termination) requires last=True; streams "
                f"{stream_ids[terminated_open].tolist()}"
            )
        self._ensure_streams(int(stream_ids.max()) + 1)
        s = stream_ids
        length = self._pend_len[s]
        switched = (length > 0) & (self._pend_agent[s] != agent_ids)
        if switched.any():
            i = int(np.flatnonzero(switched)[0])
            raise ValueError(
                f"add: stream {int(s[i])} changed agent mid-episode "
                f"({int(self._pend_agent[s[i]])} -> {int(agent_ids[i])}); end the episode with "
                "last=True first"
            )
        if last.any():
            next_obs = _as_float(next_obs, "next_obs", (num, cfg.obs_dim))

        pend = self._pending
        pend["obs"][s, length] = obs_t
        pend["action"][s, length] = action_t
        pend["log_prob"][s, length] = log_prob_t
        pend["reward"][s, length] = reward_t
        pend["discount"][s, length] = discount_t
        pend["first"][s, length] = self._pend_new_episode[s]
        pend["mask"][s, length] = True
        self._pend_new_episode[s] = False
        self._pend_agent[s] = agent_ids
        length = length + 1
        self._pend_len[s] = length

        counted = agent_ids[self.ready[agent_ids]]
        np.add.at(self.steps_inserted, agent_ids, 1)
        np.add.at(self._rl_steps, counted, 1)

        num_steps = cfg.time_steps
        full = length == num_steps
        if full.any():
            sf = s[full]
            self._store(self._take(sf), self._pend_agent[sf])
            for arr in pend.values():  # overlap by one: the last step opens the next sequence
                arr[sf, 0] = arr[sf, num_steps - 1]
            pend["first"][sf, 0] = False
            self._pend_len[sf] = 1
        if last.any():
            sl = s[last]
            pos = self._pend_len[sl]  # in [1, k]
            pend["obs"][sl, pos] = next_obs[last]
            for name in ("action", "log_prob", "reward", "discount", "first", "mask"):
                pend[name][sl, pos] = 0
            seqs = self._take(sl)
            padding = np.arange(num_steps)[None, :] > pos[:, None]
            for arr in seqs.values():
                arr[padding] = 0
            self._store(seqs, self._pend_agent[sl])
            self._pend_len[sl] = 0
            self._pend_agent[sl] = -1
            self._pend_new_episode[sl] = True

    def _take(self, streams: np.ndarray) -> dict[str, np.ndarray]:
        return {name: arr[streams] for name, arr in self._pending.items()}

    def _store(self, seqs: dict[str, np.ndarray], agents: np.ndarray) -> None:
        """FIFO-writes sequences ``seqs[name][e]`` into agent ``agents[e]``'s ring buffer."""
        order = np.argsort(agents, kind="stable")
        agents = agents[order]
        counts = np.bincount(agents, minlength=self.num_agents)
        starts = np.cumsum(counts) - counts
        rank = np.arange(agents.shape[0]) - starts[agents]
        keep = rank >= counts[agents] - self.capacity  # more than capacity in one call: newest
        slot = (self._head[agents] + rank) % self.capacity
        rows, slot, order = agents[keep], slot[keep], order[keep]
        for name, arr in self._buf.items():
            arr[rows, slot] = seqs[name][order]
        self._head = (self._head + counts) % self.capacity
        self._size = np.minimum(self._size + counts, self.capacity)
        self.sequences_inserted += counts

    def _ensure_streams(self, num_streams: int) -> None:
        current = self._pend_len.shape[0]
        if num_streams <= current:
            return
        new = max(num_streams, 2 * current)
        for name, arr in self._pending.items():
            grown = np.zeros((new,) + arr.shape[1:], arr.dtype)
            grown[:current] = arr
            self._pending[name] = grown
        self._pend_len = np.concatenate([self._pend_len, np.zeros(new - current, np.int64)])
        self._pend_agent = np.concatenate([self._pend_agent, np.full(new - current, -1)])
        self._pend_new_episode = np.concatenate(
            [self._pend_new_episode, np.ones(new - current, bool)]
        )

    # ----------------------------------------------------------------------------- sample

    def sample(
        self,
        rng: np.random.Generator,
        batch_size: int | None = None,
        agents: np.ndarray | None = None,
    ) -> Batch:
        """Uniformly samples ``batch_size`` sequences (with replacement) per trainable agent.

        Args:
          rng: the Generator that draws the indices (explicit, for reproducibility).
          batch_size: sequences per agent (``config.batch_size`` if None).
          agents: optional bool[P] restricting which agents are trained (e.g.
            ``updates_due() > 0``).

        Returns:
          a :class:`Batch` with numpy arrays of leading shape ``[P, B, k+1]``; ``ready[p]`` is
          ``agents[p]`` and "agent p holds >= min_replay_size sequences"; rows of agents that
          are not ready are zeros. Counts the sampled transitions for :meth:`updates_due`.
        """
        batch_size = self.config.batch_size if batch_size is None else int(batch_size)
        if batch_size < 1:
            raise ValueError(f"sample: batch_size={batch_size!r}, expected >= 1")
        ready = self.ready
        if agents is not None:
            agents = np.asarray(agents)
            if agents.shape != (self.num_agents,) or agents.dtype != bool:
                raise ValueError(
                    f"sample: agents must be bool[{self.num_agents}], got {agents.dtype} "
                    f"{agents.shape}"
                )
            ready = ready & agents
        rows = np.flatnonzero(ready)
        idx = rng.integers(0, self._size[rows][:, None], size=(rows.shape[0], batch_size))
        out = {}
        for name, arr in self._buf.items():
            full = np.zeros((self.num_agents, batch_size) + arr.shape[2:], arr.dtype)
            full[rows] = arr[rows[:, None], idx]
            out[name] = full
        self._rl_sampled[rows] += batch_size * self.config.sequence_length
        return Batch(**out, ready=ready)  # type: ignore[arg-type]  # numpy; jax takes it as is

    def updates_due(self) -> np.ndarray:
        """int64[P] updates owed to each agent at ``config.samples_per_insert`` (0 if not ready).

        Typical loop: ``while (due := replay.updates_due()).any(): batch = replay.sample(rng,
        agents=due > 0); state, m = update(state, batch)``.
        """
        per_update = self.config.batch_size * self.config.sequence_length
        owed = np.floor(self._rl_steps * self.config.samples_per_insert) - self._rl_sampled
        due = np.maximum(owed, 0) // per_update
        return np.where(self.ready, due, 0).astype(np.int64)

    # ----------------------------------------------------------------------------- PBT helpers

    def _agent_index(self, agent: int, what: str) -> int:
        agent = int(agent)
        if not 0 <= agent < self.num_agents:
            raise ValueError(f"{what}: agent={agent} must lie in [0, {self.num_agents})")
        return agent

    def _drop_pending(self, agent: int) -> None:
        # Streams currently playing `agent` continue mid-episode (first=False) with fresh data.
        streams = np.flatnonzero((self._pend_agent == agent) & (self._pend_len > 0))
        self._pend_len[streams] = 0
        self._pend_agent[streams] = -1

    def drop_streams(self, stream_ids: np.ndarray) -> None:
        """Discards the pending partial sequences of ``stream_ids`` (their match was lost, e.g. a
        remote rollout worker died): nothing of them is stored, and each stream's next step
        starts a new episode, possibly for another agent. Unknown or idle streams are ignored;
        lifetime counters and the rate limiter are unchanged."""
        s = np.asarray(stream_ids, dtype=np.int64).reshape(-1)
        s = s[(s >= 0) & (s < self._pend_len.shape[0])]
        self._pend_len[s] = 0
        self._pend_agent[s] = -1
        self._pend_new_episode[s] = True

    def clear(self, agent: int) -> None:
        """Empties ``agent``'s buffer and its streams' pending steps; resets its rate limiter.

        ``steps_inserted``/``sequences_inserted`` (lifetime counters) are kept.
        """
        agent = self._agent_index(agent, "clear")
        self._size[agent] = 0
        self._head[agent] = 0
        self._rl_steps[agent] = 0
        self._rl_sampled[agent] = 0
        self._drop_pending(agent)

    def copy(self, src: int | np.ndarray, dst: int | np.ndarray) -> None:
        """Agent ``dst``'s buffer becomes a copy of ``src``'s (PBT inheritance of experience);
        with arrays, ``buffer[dst[i]] = buffer[src[i]]`` for all ``i`` at once (a donor that is
        also a recipient gives its buffer from before the call).

        Each ``dst``'s pending stream steps are dropped and its rate limiter restarts at zero
        debt.
        """
        src_a = np.atleast_1d(np.asarray(src, dtype=np.int64))
        dst_a = np.atleast_1d(np.asarray(dst, dtype=np.int64))
        if src_a.shape != dst_a.shape:
            raise ValueError(f"copy: src {src_a.tolist()} and dst {dst_a.tolist()} must pair up")
        if len(set(dst_a.tolist())) != len(dst_a):
            raise ValueError(f"copy: dst {dst_a.tolist()} has repeated agents")
        for a in (*src_a, *dst_a):
            self._agent_index(a, "copy")
        keep = src_a != dst_a
        src_a, dst_a = src_a[keep], dst_a[keep]
        if not len(dst_a):
            return
        n = int(self._size[src_a].max())
        for arr in self._buf.values():
            arr[dst_a, :n] = arr[src_a, :n]  # the right side is gathered first
        self._size[dst_a] = self._size[src_a]
        self._head[dst_a] = self._head[src_a]
        for d in dst_a:
            self._rl_steps[d] = 0
            self._rl_sampled[d] = 0
            self._drop_pending(int(d))

    # ----------------------------------------------------------------------------- checkpoint

    def state_dict(self) -> dict[str, np.ndarray]:
        """All contents as numpy arrays (stored sequences up to the largest size, pending
        streams, counters); pass to ``np.savez`` and back to :meth:`load_state_dict`."""
        used = int(self._size.max())
        out = {f"buf_{name}": arr[:, :used].copy() for name, arr in self._buf.items()}
        out.update({f"pending_{name}": arr.copy() for name, arr in self._pending.items()})
        out.update(
            version=np.array(STATE_DICT_VERSION),
            capacity=np.array(self.capacity),
            size=self._size.copy(),
            head=self._head.copy(),
            steps_inserted=self.steps_inserted.copy(),
            sequences_inserted=self.sequences_inserted.copy(),
            rl_steps=self._rl_steps.copy(),
            rl_sampled=self._rl_sampled.copy(),
            pend_len=self._pend_len.copy(),
            pend_agent=self._pend_agent.copy(),
            pend_new_episode=self._pend_new_episode.copy(),
        )
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restores :meth:`state_dict` output (same ``num_agents`` and config shapes)."""
        try:
            version = int(state["version"])
            capacity = int(state["capacity"])
        except KeyError as err:
            raise ValueError(f"load_state_dict: missing key {err}") from err
        if version != STATE_DICT_VERSION:
            raise ValueError(f"load_state_dict: version {version}, expected {STATE_DICT_VERSION}")
        if capacity != self.capacity:
            raise ValueError(
                f"load_state_dict: capacity {capacity}, this replay has {self.capacity}"
            )
        per_agent = (self.num_agents,)
        for name in (
            "size",
            "head",
            "steps_inserted",
            "sequences_inserted",
            "rl_steps",
            "rl_sampled",
        ):
            if np.shape(state[name]) != per_agent:
                raise ValueError(
                    f"load_state_dict: {name} has shape {np.shape(state[name])}, expected "
                    f"{per_agent}"
                )
        for name, arr in self._buf.items():
            stored = np.asarray(state[f"buf_{name}"])
            if stored.shape[0] != self.num_agents or stored.shape[2:] != arr.shape[2:]:
                raise ValueError(
                    f"load_state_dict: buf_{name} has shape {stored.shape}, incompatible with "
                    f"{arr.shape}"
                )
            arr[...] = 0
            arr[:, : stored.shape[1]] = stored
        for name, arr in self._pending.items():
            stored = np.asarray(state[f"pending_{name}"])
            if stored.shape[1:] != arr.shape[1:]:
                raise ValueError(
                    f"load_state_dict: pending_{name} has shape {stored.shape}, expected "
                    f"(S,) + {arr.shape[1:]}"
                )
            self._pending[name] = stored.astype(arr.dtype, copy=True)
        self._size = np.asarray(state["size"], np.int64).copy()
        self._head = np.asarray(state["head"], np.int64).copy()
        self.steps_inserted = np.asarray(state["steps_inserted"], np.int64).copy()
        self.sequences_inserted = np.asarray(state["sequences_inserted"], np.int64).copy()
        self._rl_steps = np.asarray(state["rl_steps"], np.int64).copy()
        self._rl_sampled = np.asarray(state["rl_sampled"], np.int64).copy()
        self._pend_len = np.asarray(state["pend_len"], np.int64).copy()
        self._pend_agent = np.asarray(state["pend_agent"], np.int64).copy()
        self._pend_new_episode = np.asarray(state["pend_new_episode"], bool).copy()


def _as_int(x: np.ndarray, name: str, num: int | None = None) -> np.ndarray:
    arr = np.asarray(x)
    if (
        arr.ndim != 1
        or (num is not None and arr.shape[0] != num)
        or not (np.issubdtype(arr.dtype, np.integer) or arr.size == 0)
    ):
        want = f"int[{num}]" if num is not None else "int[M]"
        raise ValueError(f"add: {name} must be {want}, got dtype {arr.dtype} shape {arr.shape}")
    return arr.astype(np.int64, copy=False)


def _as_float(x: np.ndarray, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(x, np.float32)
    if arr.shape != shape:
        raise ValueError(f"add: {name} has shape {arr.shape}, expected {shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"add: {name} contains non-finite values")
    return arr
