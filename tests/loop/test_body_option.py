"""``sumo.body``: the game in another topology (the six-legged bug, or a genotype file)."""

import sqlite3

import numpy as np
import pytest

from poem import experiment
from poem.analysis.vs_scripted import scripted_kinds
from poem.configtools import ConfigError
from poem.errors import UserError
from poem.genotype import BODIES, ant_genotype, bug_genotype, named_body, save
from poem.pbt.population import SubPopulation
from poem.sim.arena import SumoConfig, build_match
from poem.sim.body import body_sizes
from poem.sim.env import AGENTS, SumoEnv
from poem.sim.scripted import make_opponent
from poem.train.loop import Trainer


@pytest.mark.parametrize("name", sorted(BODIES))
def test_body_sizes_are_the_compiled_layouts(name):
    g = BODIES[name]()
    _, layout = build_match(g, g)
    assert body_sizes(g) == (layout.n_joints, layout.n_tips)
    assert body_sizes(g) == {"ant": (8, 4), "bug": (12, 6)}[name]


def test_named_bodies_and_files(tmp_path):
    assert named_body("ant") == ant_genotype() and named_body("bug") == bug_genotype()
    path = tmp_path / "bug.json"
    save(bug_genotype(), path)
    assert named_body(str(path)) == bug_genotype()
    with pytest.raises(UserError, match="neither a built-in body"):
        named_body("worm")
    with pytest.raises(UserError, match="does not exist"):
        named_body(str(tmp_path / "missing.json"))


def test_the_learner_sizes_follow_the_body(tmp_path):
    ant = experiment.resolve("laptop")
    bug = experiment.resolve("laptop", overrides=["sumo.body=bug"])
    assert (ant.learner.obs_dim, ant.learner.act_dim) == (152, 8)
    assert (bug.learner.obs_dim, bug.learner.act_dim) == (212, 12)
    assert bug.sumo.genotype() == bug_genotype()
    path = tmp_path / "own.json"
    save(bug_genotype(), path)
    own = experiment.resolve("smoke", overrides=[f"sumo.body={path}"])
    assert own.learner.act_dim == 12
    # a saved config whose sizes are not the body's is refused by name
    data = experiment.configtools.to_dict(bug)
    data["learner"]["obs_dim"] = 152
    with pytest.raises(UserError, match="sumo.body 'bug'"):
        experiment.from_dict(data)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["league.warmup.kinds=[standing,charger]"], "league.warmup.kinds 'charger'"),
        (["sumo.body=worm"], "sumo: SumoConfig.body"),
    ],
)
def test_what_a_body_cannot_play_is_named(overrides, key):
    with pytest.raises(ConfigError, match=key):
        experiment.resolve("laptop", overrides=["sumo.body=bug", *overrides])


def test_the_presets_scripted_opponents_follow_the_body():
    assert "charger" in experiment.resolve("laptop").league.warmup.kinds
    bug = experiment.resolve("laptop", overrides=["sumo.body=bug"])
    assert bug.league.warmup.kinds == ("standing", "random")
    assert bug.league.warmup.probability == experiment.RECIPE_WARMUP.probability


def test_the_teacher_needs_the_ant():
    with pytest.raises(UserError, match="league.warm_start.teacher 'charger'"):
        experiment.resolve("laptop", overrides=["sumo.body=bug"], teacher=True)
    assert experiment.resolve("laptop", teacher=True).league.warm_start.enabled


def test_scripted_opponents_drive_the_bug():
    rng = np.random.default_rng(0)
    obs = np.zeros((3, 212))
    assert make_opponent("standing", n_joints=12).act(obs, np.zeros(3), rng).shape == (3, 12)
    a = make_opponent("random", 0.5, n_joints=12).act(obs, np.zeros(3), rng)
    assert a.shape == (3, 12) and 0 < np.abs(a).max() <= 0.5
    with pytest.raises(ValueError, match="ant's 8 hinges only"):
        make_opponent("charger", n_joints=12)
    bug = SumoConfig(body="bug")
    assert scripted_kinds(bug) == ("standing", "random")
    assert scripted_kinds(SumoConfig()) == ("standing", "random", "charger")
    with pytest.raises(UserError, match="cannot drive the game's body 'bug'"):
        scripted_kinds(bug, ["charger"])


def test_the_env_plays_the_games_body():
    env = SumoEnv(config=SumoConfig(body="bug", max_steps=5))
    obs, _ = env.reset(seed=0)
    assert obs[AGENTS[0]].shape == (212,) and env.action_space(AGENTS[0]).shape == (12,)


@pytest.mark.slow  # ≈15-45 s: a 1,200-frame run with two evaluations
def test_a_bug_league_trains_evolves_and_evaluates(tmp_path):
    cfg = experiment.resolve(
        "smoke",
        overrides=[
            "sumo.body=bug",
            "league.total_frames=1200",
            "league.warmup.probability=0.5",
            "league.warmup.kinds=[standing,random]",
            "run.scripted_eval_every_frames=600",
            "run.scripted_eval_matches=1",
            "sumo.max_steps=40",
        ],
    )
    summary = Trainer.create(cfg, tmp_path / "run", quiet=True).run()
    bug = bug_genotype()
    for agent in summary.population:
        assert agent.genotype.same_graph(bug)
        if agent.subpop is SubPopulation.BODY_FIXED:
            assert agent.genotype == bug
        else:  # drawn around the bug, within its bounds
            lo, hi = bug.bounds
            v = agent.genotype.to_vector()
            assert agent.genotype != bug and np.all((lo <= v) & (v <= hi))
    con = sqlite3.connect(tmp_path / "run" / "league.sqlite")
    names = {
        r[0] for r in con.execute("select distinct name from metrics where name like 'eval/%'")
    }
    con.close()
    assert {n.split("/")[1] for n in names} == {"standing", "random"}
    assert summary.competence is not None and summary.competence.evaluations == 2
