"""The Ray backend (issue 7): same experience layout and run semantics as the serial executor,
rollout workers that die are restarted without corrupting the league, the driver resumes.

Needs the optional extra (``pip install -e '.[ray]'``); skipped without it. One local Ray with 2
CPUs is shared by the module.
"""

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest

ray = pytest.importorskip(
    "ray", reason="the Ray backend tests need the optional extra: pip install -e '.[ray]'"
)

import poem  # noqa: E402
from poem import experiment  # noqa: E402
from poem.genotype import ant_genotype  # noqa: E402
from poem.learner import svg0  # noqa: E402
from poem.runtime.executor import SerialExecutor  # noqa: E402
from poem.runtime.ray_backend import RayExecutor, make_executor  # noqa: E402
from poem.store.checkpoint import latest_checkpoint  # noqa: E402
from poem.train.loop import Trainer  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group("ray")]  # one local Ray per process
REPO = Path(poem.__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cluster():
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    if started:
        ray.shutdown()


def _smoke(**over):
    return experiment.resolve("smoke", None, [f"{k}={v}" for k, v in over.items()])


def _matches(run):
    con = sqlite3.connect(Path(run) / "league.sqlite")
    rows = con.execute(
        "select id, agent_a, agent_b, outcome, reason, length, "
        "rating_a_after, rating_b_after from matches order by id"
    ).fetchall()
    con.close()
    return rows


def _event_frames(run):
    con = sqlite3.connect(Path(run) / "league.sqlite")
    rows = con.execute("select distinct total_frames from evolution_events order by 1").fetchall()
    con.close()
    return [r[0] for r in rows]


def _events_per_frame(run):
    con = sqlite3.connect(Path(run) / "league.sqlite")
    rows = con.execute("select total_frames, count(*) from evolution_events group by 1").fetchall()
    con.close()
    return dict(rows)


def _assert_consistent(run, summary):
    rows = _matches(run)
    assert [r[0] for r in rows] == list(range(summary.matches))  # contiguous, no duplicates
    assert all(r[1] != r[2] for r in rows)
    last = {}
    for r in rows:
        last[r[1]], last[r[2]] = r[6], r[7]
    for a in summary.population:  # final ratings = the last rating each agent got in the log
        if a.id in last and a.generation == 0:
            assert a.rating == pytest.approx(last[a.id])
    return rows


# ---------------------------------------------------------------------------------- executor
def test_experience_layout_matches_the_serial_executor(cluster):
    cfg = _smoke()
    n = 5
    policy = svg0.policy_params(svg0.init(jax.random.key(0), cfg.learner, 4))
    g = ant_genotype()
    slots, agents = np.arange(n), np.array([[0, 1], [2, 3], [1, 2], [3, 0], [0, 2]])
    serial = SerialExecutor(n, cfg.sumo, nthread=1)
    remote = RayExecutor(n, cfg.sumo, n_workers=2)
    try:
        for ex in (serial, remote):
            ex.start(slots, agents, [(g, g)] * n, np.arange(n) + 7)
        assert remote.running().tolist() == [True] * n
        key = jax.random.key(3)
        a, b = serial.step(policy, key), remote.step(policy, key)
        for name in ("stream_ids", "agent_ids", "obs", "discount", "last", "finished_slots"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name  # same start states
        assert np.array_equal(b.stream_ids, (2 * slots[:, None] + np.arange(2)).reshape(-1))
        for name in ("action", "log_prob", "reward", "next_obs"):
            assert getattr(a, name).shape == getattr(b, name).shape, name
            assert getattr(a, name).dtype == getattr(b, name).dtype, name
        assert set(a.terms) == set(b.terms) and b.aborted_slots.size == 0
        # the worker-specific keys give different acting noise than the serial executor
        assert not np.allclose(a.action, b.action)
        remote.step(policy, jax.random.key(4))
        assert remote.counters["policy_versions"] == 1  # same object: sent once
        remote.step(
            svg0.policy_params(svg0.init(jax.random.key(1), cfg.learner, 4)), jax.random.key(5)
        )
        assert remote.counters["policy_versions"] == 2
        assert remote.stats()["max_stale_steps"] == 0
    finally:
        remote.close()


def test_make_executor_builds_workers_for_the_cluster_cpus(cluster):
    cfg = _smoke(**{"run.backend": "ray", "run.physics_threads": 1})
    ex = make_executor(cfg)
    try:
        assert isinstance(ex, RayExecutor) and ex.n_workers == 2 and not ex._owns_ray
        assert [s.tolist() for s in ex.shares] == [[0, 1], [2, 3]]
        assert len(set(ex.worker_pids)) == 2
    finally:
        ex.close()
    assert ray.is_initialized()  # it did not start Ray, so it leaves it running


def test_steps_per_call_buffers_a_block_and_bounds_staleness(cluster):
    cfg = _smoke()
    policy = svg0.policy_params(svg0.init(jax.random.key(0), cfg.learner, 4))
    newer = svg0.policy_params(svg0.init(jax.random.key(1), cfg.learner, 4))
    g = ant_genotype()
    ex = RayExecutor(4, cfg.sumo, n_workers=2, steps_per_call=4)
    try:
        ex.start(
            np.arange(4), np.array([[0, 1], [2, 3], [1, 2], [3, 0]]), [(g, g)] * 4, np.arange(4)
        )
        obs = None
        for t in range(8):
            exp = ex.step(policy if t < 2 else newer, jax.random.key(t))
            assert len(exp.stream_ids) == 8
            if obs is not None:  # consecutive steps of the same matches
                assert np.array_equal(exp.obs, obs)
            obs = exp.next_obs
        assert ex.counters["calls"] == 2 and ex.counters["steps"] == 8
        assert ex.counters["stale_steps"] == 2 and ex.counters["max_stale_steps"] <= 3
    finally:
        ex.close()


# ---------------------------------------------------------------------------------- runs
def test_smoke_run_has_the_serial_run_semantics(cluster, tmp_path):
    cfg = _smoke(**{"run.physics_threads": 1})
    s_serial = Trainer.create(cfg, tmp_path / "serial", quiet=True).run()
    ex = RayExecutor(cfg.league.n_matches, cfg.sumo, n_workers=2)
    try:
        s_ray = Trainer.create(cfg, tmp_path / "ray", quiet=True, executor=ex).run()
    finally:
        ex.close()
    # identical: the frame clock (every slot is refilled at once: 8 frames per step), hence the
    # frames at which evolution rounds and checkpoints happen, and the agent set
    assert s_ray.total_frames == s_serial.total_frames
    assert [(a.id, a.subpop) for a in s_ray.population] == [
        (a.id, a.subpop) for a in s_serial.population
    ]
    # events happen only in the scheduled rounds; whether a round finds an eligible pair
    # depends on each agent's frame count, which differs (below), so a round may be empty in one
    ev = cfg.league.evolution
    rounds = set(
        range(ev.warmup_frames, s_serial.total_frames + 1, cfg.league.evolution_interval_frames)
    )
    ray_frames, serial_frames = (set(_event_frames(tmp_path / r)) for r in ("ray", "serial"))
    assert ray_frames <= rounds and serial_frames <= rounds
    assert len(ray_frames ^ serial_frames) <= 1 and len(ray_frames & serial_frames) >= 2
    assert (
        latest_checkpoint(tmp_path / "ray" / "checkpoints").name
        == latest_checkpoint(tmp_path / "serial" / "checkpoints").name
    )
    # within tolerance (acting noise differs, so match lengths and outcomes do, and with them
    # the match-making draws and every agent's frame count, hence who is eligible when)
    assert abs(s_ray.matches - s_serial.matches) <= max(3, 0.2 * s_serial.matches)
    n_agents = len(s_serial.population)
    for s, run in ((s_serial, "serial"), (s_ray, "ray")):
        per_event = _events_per_frame(tmp_path / run)
        assert s.evolution_events == sum(per_event.values()) > 0
        assert all(1 <= n <= n_agents for n in per_event.values())
    _assert_consistent(tmp_path / "ray", s_ray)
    assert ex.counters["restarts"] == 0 and ex.counters["matches_aborted"] == 0
    assert ex.counters["matches_finished"] == s_ray.matches
    # the policy is sent once per update round, not per step
    assert 1 < ex.counters["policy_versions"] < ex.counters["steps"]


def test_two_ray_runs_with_the_same_workers_are_identical(cluster, tmp_path):
    """Fixed n_workers and steps_per_call: every random choice is keyed, so two runs agree
    match for match (they differ from a serial run of the same seed: other acting noise)."""
    cfg = _smoke(**{"run.physics_threads": 1, "league.total_frames": 2_000})
    rows = []
    for name in ("a", "b"):
        ex = RayExecutor(cfg.league.n_matches, cfg.sumo, n_workers=2, steps_per_call=2)
        try:
            Trainer.create(cfg, tmp_path / name, quiet=True, executor=ex).run()
        finally:
            ex.close()
        rows.append(_matches(tmp_path / name))
    assert len(rows[0]) > 5 and rows[0] == rows[1]


def test_more_threads_per_worker_than_a_node_has_waits_only_the_timeout(cluster):
    """A joined cluster may autoscale: warned, then the run fails after
    run.ray_ready_timeout_s naming what the cluster has (a Ray this process started itself
    fails at once: it cannot grow)."""
    cfg = _smoke(**{"run.backend": "ray", "run.physics_threads": 4, "run.ray_ready_timeout_s": 4})
    t0 = time.time()
    with pytest.raises(RuntimeError, match="did not start 1 rollout workers of 4 CPU"):
        make_executor(cfg)
    assert time.time() - t0 < 60
    assert ray.is_initialized()  # the test's Ray stays up


def test_a_ray_started_here_with_too_few_cpus_fails_at_once(monkeypatch):
    import poem.runtime.ray_backend as rb

    shut = []
    monkeypatch.setattr(rb, "init_ray", lambda address=None: True)  # "this call started it"
    monkeypatch.setattr(ray, "nodes", lambda: [{"Alive": True, "Resources": {"CPU": 2.0}}])
    monkeypatch.setattr(ray, "shutdown", lambda: shut.append(True))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    cfg = _smoke(**{"run.backend": "ray", "run.physics_threads": 4})
    with pytest.raises(ValueError, match=r"run.physics_threads=4.*has 2"):
        rb.make_executor(cfg)
    assert shut == [True]


def test_workers_that_cannot_be_placed_time_out_with_a_message(cluster):
    cfg = _smoke()
    with pytest.raises(RuntimeError, match="did not start 3 rollout workers"):
        RayExecutor(cfg.league.n_matches, cfg.sumo, n_workers=3, ready_timeout_s=5)


class _KillOnce(RayExecutor):
    kill_at = 150

    def step(self, policy, key):
        if self.counters["steps"] == self.kill_at:
            ray.kill(self.workers[0])
        return super().step(policy, key)


def test_killed_rollout_worker_is_restarted_and_the_league_stays_consistent(cluster, tmp_path):
    cfg = _smoke(**{"league.total_frames": 2000, "run.physics_threads": 1})
    ex = _KillOnce(cfg.league.n_matches, cfg.sumo, n_workers=2)
    try:
        trainer = Trainer.create(cfg, tmp_path / "run", quiet=True, executor=ex)
        s = trainer.run()
    finally:
        ex.close()
    c = ex.counters
    assert c["restarts"] == 1 and ex.restarts.tolist() == [1, 0]
    assert c["matches_aborted"] == 2  # worker 0's two running matches
    assert s.total_frames >= 2000
    rows = _assert_consistent(tmp_path / "run", s)
    # every started match is recorded once, aborted (never recorded) or still running
    assert len(rows) == c["matches_finished"] == s.matches
    assert c["matches_started"] == (
        c["matches_finished"] + c["matches_aborted"] + int(ex.running().sum())
    )


_DRIVER = """
import sys
from poem import experiment
from poem.train.loop import Trainer
from poem.runtime.ray_backend import RayExecutor
cfg = experiment.resolve("smoke", None, ["league.total_frames=40000",
                                         "run.checkpoint_every_frames=1500",
                                         "run.physics_threads=1"])
ex = RayExecutor(cfg.league.n_matches, cfg.sumo, n_workers=2, address=sys.argv[2])
Trainer.create(cfg, sys.argv[1], quiet=True, executor=ex).run()
"""


def test_killed_driver_resumes_without_loss_or_duplicates(cluster, tmp_path):
    out = tmp_path / "killed"
    env = {
        **os.environ,
        "JAX_PLATFORMS": "cpu",
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    log = tmp_path / "driver.log"
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_DRIVER), str(out), cluster],
        stdout=subprocess.DEVNULL,
        stderr=log.open("wb"),
        env=env,
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            ck = latest_checkpoint(out / "checkpoints") if (out / "checkpoints").exists() else None
            if ck is not None and int(ck.name.split("-")[1]) >= 1500:
                break
            time.sleep(0.2)
        assert proc.poll() is None, log.read_text()[-3000:]
        time.sleep(0.5)  # let it write matches past the checkpoint
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    before = _matches(out)
    assert len(before) > 0
    budget = int(latest_checkpoint(out / "checkpoints").name.split("-")[1]) + 1000
    ex = RayExecutor(4, _smoke().sumo, n_workers=2)  # waits for the dead driver's CPUs
    try:
        trainer = Trainer.resume(out, quiet=True, max_frames=budget, executor=ex)
        resumed_from = trainer.counters.total_frames
        resumed_matches = trainer.counters.next_match_id
        agents_before = {a.id for a in trainer.population}
        s = trainer.run()
    finally:
        ex.close()
    rows = _assert_consistent(out, s)
    assert s.total_frames > resumed_from
    assert {a.id for a in s.population} == agents_before
    kept = [r for r in before if r[0] < resumed_matches]  # recorded before the checkpoint
    assert len(kept) == resumed_matches > 0
    assert rows[: len(kept)] == kept
