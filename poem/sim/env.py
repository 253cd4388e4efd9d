"""``SumoEnv``: one sumo match as a PettingZoo ``ParallelEnv`` (gymnasium spaces).

Same rules, observations and rewards as :class:`poem.sim.batch.MatchBatch` (both call
:mod:`poem.sim.rules`), on one ``MjData`` stepped with ``mj_step``: for the same bodies, episode
seed and actions the two give the same trajectories (tested). Like MatchBatch, a control step
is ``frame_skip`` plain ``mj_step`` calls with no forward stage recomputed afterwards: torso
poses come from qpos and are current, end effectors, joint positions and joint accelerations
are one physics timestep old (see :class:`poem.sim.rules.Frame`), and so is every derived field
of ``self.data`` (``render`` draws the bodies where they were one physics timestep earlier).

    env = SumoEnv(genotypes=(ant_genotype(), ant_genotype()))
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step(
        {a: env.action_space(a).sample() for a in env.agents})

``infos[agent]`` holds ``outcome``/``reason`` names, ``unstable`` and every reward term.
Bodies can be changed per episode with ``reset(options={"genotypes": (g_a, g_b)})``, and the
shaping weights per side with ``options={"weights": w}``, w of shape (2, T) in the order of
:data:`poem.sim.arena.SHAPING_TERMS` (as ``MatchBatch.reset(weights=...)``; the training loop
passes its annealing schedules' values this way). Without it the config's weights hold
(``RewardConfig.base_weights``); schedules are a function of an agent's frames, which a single
env does not know.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from poem.genotype import Genotype
from poem.sim import rules
from poem.sim.arena import SHAPING_TERMS, ModelCache, SumoConfig
from poem.sim.body import BLOW_UP_WARNINGS

AGENTS = ("player_0", "player_1")


class SumoEnv(ParallelEnv):
    metadata = {
        "name": "poem_sumo_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 40,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        genotypes: tuple[Genotype, Genotype] | None = None,
        config: SumoConfig = SumoConfig(),
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self._size = (width, height)
        self._cache = ModelCache(config, maxsize=16)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._genotypes = genotypes or (config.genotype(), config.genotype())
        self._load(self._genotypes)
        self._seed_rng = np.random.default_rng()
        self._renderer: Any = None
        self._steps = 0
        self._status: rules.Status | None = None
        self._weights: np.ndarray | None = None  # (1, 2, T) shaping weights of this episode

    def _load(self, genotypes: tuple[Genotype, Genotype]) -> None:
        self.model, self.layout = self._cache.get(*genotypes)
        self.data = mujoco.MjData(self.model)
        d = rules.observation_size(self.layout.n_joints, self.layout.n_tips)
        self._obs_space = spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(self.layout.n_joints,), dtype=np.float32)
        self._renderer = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    @property
    def observation_layout(self) -> list[tuple[str, slice]]:
        return rules.observation_layout(self.layout.n_joints, self.layout.n_tips)

    def _frame(self) -> rules.Frame:
        d = self.data
        return rules.Frame(
            d.qpos[None],
            d.qvel[None],
            d.qacc[None],
            d.xpos[None],
            d.xmat[None],
            d.xanchor[None],
            d.site_xpos[None],
        ).map(np.copy)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if options and "genotypes" in options:
            self._genotypes = tuple(options["genotypes"])
            self._load(self._genotypes)
        self._weights = None
        if options and options.get("weights") is not None:
            w = np.asarray(options["weights"], dtype=np.float64)
            if w.shape != (2, len(SHAPING_TERMS)) or not np.isfinite(w).all():
                raise ValueError(
                    f"reset: options['weights'] must be finite, of shape "
                    f"(2, {len(SHAPING_TERMS)}) (sides × {SHAPING_TERMS}), got "
                    f"shape {w.shape}"
                )
            self._weights = w[None]
        if seed is None:
            seed = int(self._seed_rng.integers(2**31))
        else:
            self._seed_rng = np.random.default_rng(seed)
            for i, agent in enumerate(self.possible_agents):
                self._act_space.seed(seed + i) if agent else None
        start = rules.sample_start(
            np.random.default_rng(seed), self.config.arena, self.layout.n_joints
        )
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = rules.start_qpos(self.model.qpos0, self.layout, start)
        mujoco.mj_forward(self.model, self.data)
        self._steps = 0
        self.agents = list(self.possible_agents)
        frame = self._frame()
        self._status = rules.status(frame, self.layout, self.config)
        obs = rules.observe(
            frame, self.layout, self.config.arena, np.zeros(1), self.config.max_steps
        )
        return (
            {a: obs[0, i] for i, a in enumerate(self.possible_agents)},
            {a: {} for a in self.possible_agents},
        )

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        act = np.zeros((1, 2, self.layout.n_joints))
        for i, a in enumerate(self.possible_agents):
            if a in actions and actions[a] is not None:
                act[0, i] = np.asarray(actions[a], dtype=np.float64).reshape(-1)
        act = np.clip(np.nan_to_num(act), -1.0, 1.0)
        for s in range(2):
            self.data.ctrl[self.layout.actuators[s]] = act[0, s]
        bad_before = _blow_ups(self.data)
        failed = False
        try:
            # no forward stage after the substeps, as in MatchBatch (see the module docstring)
            for _ in range(self.config.physics.frame_skip):
                mujoco.mj_step(self.model, self.data)
        except mujoco.FatalError:
            failed = True
        self._steps += 1
        with np.errstate(all="ignore"):  # a blown-up state is flagged just below, never raised
            frame = self._frame()
        reset = _blow_ups(self.data) > bad_before
        unstable = np.array([failed or reset]) | rules.frame_unstable(
            frame, self.config.velocity_limit
        )
        if unstable[0]:
            frame = frame.map(lambda x: np.zeros_like(np.nan_to_num(x)))
        assert self._status is not None
        self._status, res = rules.judge(
            self._status,
            frame,
            self.layout,
            self.config,
            np.array([self._steps]),
            unstable,
            self._weights,
        )
        obs = {a: res.obs[0, i] for i, a in enumerate(self.possible_agents)}
        rew = {a: float(res.reward[0, i]) for i, a in enumerate(self.possible_agents)}
        term = {a: bool(res.terminated[0]) for a in self.possible_agents}
        trunc = {a: bool(res.truncated[0]) for a in self.possible_agents}
        infos = {
            a: {
                "outcome": rules.OUTCOME_NAMES[int(res.outcome[0])],
                "reason": rules.REASON_NAMES[int(res.reason[0])],
                "unstable": bool(res.unstable[0]),
                "reward_terms": {k: float(v[0, i]) for k, v in res.terms.items()},
            }
            for i, a in enumerate(self.possible_agents)
        }
        if res.terminated[0] or res.truncated[0]:
            self.agents = []
        return obs, rew, term, trunc, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from poem.sim.gl import make_renderer

        if self._renderer is None:
            self._renderer = make_renderer(self.model, *self._size)
        self._renderer.update_scene(self.data, camera="overview")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _blow_ups(data: mujoco.MjData) -> int:
    """How often MuJoCo has reset ``data`` from a diverged state (see ``BLOW_UP_WARNINGS``)."""
    return sum(int(data.warning[w].number) for w in BLOW_UP_WARNINGS)
