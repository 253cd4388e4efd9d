"""End-to-end tests of `poem train` on the smoke preset (tiny budgets)."""

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from poem import experiment
from poem.cli import main
from poem.genotype import ant_genotype
from poem.pbt.population import SubPopulation
from poem.store.checkpoint import latest_checkpoint
from poem.train.loop import Trainer


def _smoke(**over):
    sets = [f"{k}={v}" for k, v in over.items()]
    return experiment.resolve("smoke", None, sets)


def _matches(run):
    con = sqlite3.connect(run / "league.sqlite")
    rows = con.execute(
        "select id, agent_a, agent_b, outcome, reason, length, "
        "rating_a_after, rating_b_after from matches order by id"
    ).fetchall()
    con.close()
    return rows


def test_smoke_run_database_and_checkpoint_are_consistent(smoke_trained):
    out, s = smoke_trained
    assert s.total_frames >= 6000 and s.matches > 0
    rows = _matches(out)
    assert [r[0] for r in rows] == list(range(s.matches))  # contiguous, no duplicates
    assert all(r[1] != r[2] for r in rows)
    # final ratings equal the last rating each agent got in the match log
    last = {}
    for r in rows:
        last[r[1]], last[r[2]] = r[6], r[7]
    for a in s.population:
        if a.id in last and a.generation == 0:
            assert a.rating == pytest.approx(last[a.id])
    con = sqlite3.connect(out / "league.sqlite")
    # Elo is zero-sum in every logged match (unrated unstable ones change nothing), whether or
    # not agents inherited ratings since
    deltas = con.execute(
        "select rating_a_after - rating_a_before, rating_b_after - "
        "rating_b_before, reason from matches"
    ).fetchall()
    assert deltas and all(da + db == pytest.approx(0.0, abs=1e-9) for da, db, _ in deltas)
    assert all(da == db == 0.0 for da, db, why in deltas if why == "unstable")
    assert any(da != 0.0 for da, _, _ in deltas)
    assert con.execute("pragma journal_mode").fetchone()[0] == "wal"
    n_events = con.execute("select count(*) from evolution_events").fetchone()[0]
    assert n_events == s.evolution_events > 0
    con.close()
    ck = latest_checkpoint(out / "checkpoints")
    assert ck is not None and int(ck.name.split("-")[1]) == s.total_frames
    # body-fixed agents never change body
    for a in s.population.by_subpop(SubPopulation.BODY_FIXED):
        assert a.genotype == ant_genotype()
    # the resolved config is saved and loads back to the same config
    from poem import configtools

    cfg = configtools.from_dict(
        experiment.ExperimentConfig, configtools.load_yaml(out / "config.yaml")
    )
    assert cfg == _smoke()


@pytest.mark.slow  # ≈30 s; the learner's own determinism test stays in the default tier
def test_two_seeded_runs_are_identical(tmp_path):
    cfg = _smoke(**{"league.total_frames": 2500})
    s1 = Trainer.create(cfg, tmp_path / "a", quiet=True).run()
    s2 = Trainer.create(cfg, tmp_path / "b", quiet=True).run()
    assert _matches(tmp_path / "a") == _matches(tmp_path / "b")
    assert np.array_equal(s1.population.ratings(), s2.population.ratings())
    assert [a.genotype for a in s1.population] == [a.genotype for a in s2.population]
    cfg3 = _smoke(**{"league.total_frames": 2500, "run.seed": 1})
    Trainer.create(cfg3, tmp_path / "c", quiet=True).run()
    assert _matches(tmp_path / "c") != _matches(tmp_path / "a")


@pytest.mark.slow
def test_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "poem.cli",
        "train",
        "--preset",
        "smoke",
        "--out",
        str(out),
        "--quiet",
        "--set",
        "league.total_frames=40000",
        "--set",
        "run.checkpoint_every_frames=1500",
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    deadline = time.time() + 120
    while time.time() < deadline:
        ck = latest_checkpoint(out / "checkpoints") if (out / "checkpoints").exists() else None
        if ck is not None and int(ck.name.split("-")[1]) >= 3000:
            break
        time.sleep(0.2)
    time.sleep(0.5)  # let it write matches past the checkpoint
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _matches(out)
    assert len(before) > 0
    trainer = Trainer.resume(out, quiet=True, max_frames=trainer_budget(out))
    resumed_from = trainer.counters.total_frames
    resumed_matches = trainer.counters.next_match_id
    agents_before = {a.id for a in trainer.population}
    s = trainer.run()
    rows = _matches(out)
    ids = [r[0] for r in rows]
    assert ids == list(range(len(ids)))  # no duplicate, no gap
    assert s.total_frames > resumed_from
    assert {a.id for a in s.population} == agents_before
    # every match recorded before the checkpoint is still there, unchanged
    kept = [r for r in before if r[0] < resumed_matches]
    assert len(kept) == resumed_matches > 0
    assert rows[: len(kept)] == kept


def trainer_budget(out):
    ck = latest_checkpoint(out / "checkpoints")
    return int(ck.name.split("-")[1]) + 1500


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "league.bogus=1"], "league.bogus"),
        (["--set", "league.n_matches=abc"], "league.n_matches"),
        (["--set", "league.n_body_fixed=1", "--set", "league.n_body_improving=0"], "at least 2"),
        (["--set", "league.evolution.threshold=1.5"], "threshold"),
        (["--set", "nonsense"], "key.path=value"),
        (["--set", "run.seed=-1"], "run.seed"),
        (["--set", "hparams.discount=1.5"], "hparams.discount"),
        (["--set", "hparams.target_update_period=150.7"], "hparams.target_update_period"),
        (["--set", "run.physics_threads=-4"], "run.physics_threads"),
        (["--set", "league.initial_rating=900"], "league.initial_rating"),
        (["--set", "sumo.physics.joint_damping=-1"], "joint_damping"),
    ],
)
def test_bad_config_fails_before_any_work(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    code = main(["train", "--preset", "smoke", "--out", str(out), *args])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_missing_run_dir_for_resume(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err


def test_refuses_to_overwrite_an_existing_run(smoke_run, capsys):
    out = smoke_run
    assert main(["train", "--preset", "smoke", "--out", str(out)]) == 2


def test_resume_with_saved_replay_drops_abandoned_episodes(tmp_path):
    """With run.save_replay the buffers travel with the checkpoint; the streams of matches that
    were running are cut, so the resumed run's new matches can reuse their stream ids."""
    cfg = _smoke(
        **{
            "league.total_frames": 3000,
            "run.save_replay": "true",
            "run.checkpoint_every_frames": 1000,
        }
    )
    Trainer.create(cfg, tmp_path / "r", quiet=True, max_frames=1500).run()
    t = Trainer.resume(tmp_path / "r", quiet=True)
    sizes_before = t.replay.sizes.copy()
    assert sizes_before.sum() > 0  # the buffers came back
    s = t.run()
    assert s.total_frames >= 3000
    assert [r[0] for r in _matches(tmp_path / "r")] == list(range(s.matches))


@pytest.mark.slow
def test_recipients_act_with_their_inherited_networks_right_after_an_event(tmp_path, monkeypatch):
    """After an inheritance the acting snapshot is refreshed: the step after the event acts
    with the networks just copied (not with the snapshot taken before the copy)."""
    import jax

    from poem.learner import svg0

    copied = []
    real = svg0.copy_agent

    def spy(state, donors, recipients):
        out = real(state, donors, recipients)
        copied.append((np.asarray(recipients), jax.device_get(out.actor_params)))
        return out

    monkeypatch.setattr(svg0, "copy_agent", spy)
    cfg = _smoke(**{"league.total_frames": 4000, "league.evolution.threshold": 0.99})
    trainer = Trainer.create(cfg, tmp_path / "r", quiet=True)
    seen = []
    step = trainer.executor.step

    def recording_step(policy, key):
        if copied and not seen:
            seen.append(jax.device_get(policy.actor_params))
        return step(policy, key)

    monkeypatch.setattr(trainer.executor, "step", recording_step)
    trainer.run()
    assert seen, "no inheritance happened"
    recipients, after_copy = copied[0]
    assert len(recipients)
    for acted, copy in zip(
        jax.tree_util.tree_leaves(seen[0]), jax.tree_util.tree_leaves(after_copy), strict=True
    ):
        np.testing.assert_array_equal(acted, copy)


def test_a_run_of_the_old_observation_size_is_refused_with_the_reason(tmp_path, capsys):
    """Runs made before the opponent's joint accelerations were observed (144 values) cannot
    be resumed by this version: the error says why instead of failing inside the networks."""
    import yaml

    out = tmp_path / "old"
    Trainer.create(_smoke(**{"league.total_frames": 600}), out, quiet=True, max_frames=300).run()
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    cfg["learner"]["obs_dim"] = experiment.LEGACY_OBS_DIM
    (out / "config.yaml").write_text(yaml.safe_dump(cfg))
    assert main(["train", "--resume", str(out)]) != 0
    err = capsys.readouterr().err
    assert "learner.obs_dim" in err and "poem < 0.2" in err and "152" in err


def _last_checkpoint_counters(out):
    from poem.store.checkpoint import load_checkpoint

    return load_checkpoint(latest_checkpoint(out / "checkpoints")).payload["counters"]


def test_an_exception_inside_a_step_writes_no_torn_checkpoint(tmp_path, monkeypatch):
    """A step that fails half-way (here: after rating its matches, while logging them) must not
    be checkpointed: the resumed run would skip the match ids that were never written."""
    from poem.store.league import LeagueLog

    cfg = _smoke(**{"league.total_frames": 3000, "run.checkpoint_every_frames": 1000})
    out = tmp_path / "r"
    calls = {"n": 0}
    real = LeagueLog.log_matches

    def failing(self, rows):
        calls["n"] += 1
        if calls["n"] == 4:  # at 2,400 frames, after the checkpoints at 1,000 and 2,000
            raise KeyboardInterrupt  # e.g. a second Ctrl-C inside the step
        return real(self, rows)

    monkeypatch.setattr(LeagueLog, "log_matches", failing)
    with pytest.raises(KeyboardInterrupt):
        Trainer.create(cfg, out, quiet=True).run()
    monkeypatch.setattr(LeagueLog, "log_matches", real)
    c = _last_checkpoint_counters(out)
    assert c["next_checkpoint_at"] > c["total_frames"]  # the schedule is saved advanced
    recorded = [r[0] for r in _matches(out)]
    assert c["next_match_id"] - 1 <= max(recorded)  # every match it counts was written
    s = Trainer.resume(out, quiet=True).run()
    ids = [r[0] for r in _matches(out)]
    assert ids == list(range(s.matches))  # no gap, no duplicate


def test_ctrl_c_stops_after_the_step_and_checkpoints(tmp_path):
    """The first SIGINT asks the loop to stop at the end of the step; the final checkpoint is
    of that step and the run resumes from it."""
    cfg = _smoke(**{"league.total_frames": 6000, "run.checkpoint_every_frames": 100000})
    out = tmp_path / "r"

    def interrupt(trainer):
        if trainer.counters.total_frames < 6000:
            os.kill(os.getpid(), signal.SIGINT)

    # (the handler before the run: Python's default, or SIG_IGN in a process started in the
    # background by a non-interactive shell)
    before = signal.getsignal(signal.SIGINT)
    s = Trainer.create(cfg, out, quiet=True).run(callback=interrupt, callback_every=1500)
    assert 1500 <= s.total_frames < 3000 and s.interrupted
    assert _last_checkpoint_counters(out)["total_frames"] == s.total_frames
    assert [r[0] for r in _matches(out)] == list(range(s.matches))
    assert signal.getsignal(signal.SIGINT) == before  # restored
    assert Trainer.resume(out, quiet=True).run().total_frames >= 6000


@pytest.mark.slow  # 10-30 s; the default tier must stay under 5 min on 2 cores
def test_resume_refuses_when_every_checkpoint_is_damaged(tmp_path):
    from poem.store.checkpoint import list_checkpoints

    out = tmp_path / "r"
    Trainer.create(
        _smoke(**{"league.total_frames": 2000, "run.checkpoint_every_frames": 1000}),
        out,
        quiet=True,
    ).run()
    before = _matches(out)
    for ck in list_checkpoints(out / "checkpoints"):
        f = ck / "learner.bin"
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.warns(Warning), pytest.raises(ValueError, match="no checkpoint .* intact"):
        Trainer.resume(out, quiet=True)
    assert _matches(out) == before  # nothing truncated


def test_checkpoints_sync_the_database_first(tmp_path, monkeypatch):
    from poem.store.league import LeagueLog
    from poem.train import session

    order = []
    monkeypatch.setattr(LeagueLog, "sync", lambda self: order.append("sync"))
    real = session.save_checkpoint
    monkeypatch.setattr(
        session, "save_checkpoint", lambda *a, **k: order.append("save") or real(*a, **k)
    )
    Trainer.create(_smoke(**{"league.total_frames": 1000}), tmp_path / "r", quiet=True).run()
    assert order and order[0] == "sync" and all(order[i] == "sync" for i in range(0, len(order), 2))


def test_resume_rejects_flags_it_would_ignore(smoke_run, capsys):
    out = smoke_run
    assert main(["train", "--resume", str(out), "--seed", "3"]) == 2
    assert "--seed" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--runs", "0"], "--runs must be >= 1"),
        (["--backend", "serial", "--address", "auto"], "--address joins a Ray cluster"),
    ],
)
def test_train_flags_that_would_be_ignored_are_refused(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    assert main(["train", "--preset", "smoke", "--out", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_gl_backend_that_cannot_load_is_named_not_a_traceback():
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    r = subprocess.run(
        [sys.executable, "-m", "poem.cli", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert "MUJOCO_GL='bogus'" in r.stderr and "Traceback" not in r.stderr


def test_the_summary_of_a_resumed_run_counts_this_session(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(
            [
                "train",
                "--preset",
                "smoke",
                "--set",
                "league.total_frames=1000",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    first = " ".join(capsys.readouterr().out.split())
    frames = re.search(r"([\d,]+) frames in \d+ s \(", first)
    assert frames and int(frames.group(1).replace(",", "")) >= 1000  # said once, not twice
    assert "this session" not in first
    assert re.search(
        r"draws in the whole run: \d+% of [\d,]+ rated matches|no rated matches", first
    )
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert "nothing to do" in capsys.readouterr().out
    import yaml

    path = out / "config.yaml"
    cfg = yaml.safe_load(path.read_text())
    cfg["league"]["total_frames"] = 2000
    path.write_text(yaml.safe_dump(cfg))
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "of them in this session, resumed at 1,0" in text


def test_resume_refuses_an_edited_config_but_takes_a_longer_budget(tmp_path):
    import yaml

    out = tmp_path / "r"
    Trainer.create(_smoke(**{"league.total_frames": 1000}), out, quiet=True).run()
    path = out / "config.yaml"
    original = yaml.safe_load(path.read_text())
    edited = yaml.safe_load(path.read_text())
    edited["league"]["elo_k"] = 99.0
    edited["league"]["evolution"]["threshold"] = 0.3
    path.write_text(yaml.safe_dump(edited))
    with pytest.raises(ValueError, match=r"league\.elo_k.*league\.evolution\.threshold"):
        Trainer.resume(out, quiet=True)
    longer = dict(original, league={**original["league"], "total_frames": 2000})
    path.write_text(yaml.safe_dump(longer))
    assert Trainer.resume(out, quiet=True).run().total_frames >= 2000


def test_one_training_process_per_run_directory(tmp_path):
    """A second trainer of the same run is refused while the first holds it (e.g. a second
    `poem train --resume` of a running run), and admitted once it is done."""
    out = tmp_path / "r"
    first = Trainer.create(_smoke(**{"league.total_frames": 600}), out, quiet=True)
    with pytest.raises(ValueError, match=f"being trained by another process .pid {os.getpid()}"):
        Trainer.resume(out, quiet=True)
    first.run()
    second = Trainer.resume(out, quiet=True)  # the finished run's lock was released
    second.close()
    Trainer.resume(out, quiet=True).close()


def test_the_final_checkpoint_is_not_rewritten_at_the_same_frame(tmp_path, monkeypatch):
    """A budget that ends on a periodic checkpoint does not write (swap in) the same
    checkpoint again at the end."""
    from poem.train import session

    frames = []
    real = session.save_checkpoint

    def spy(directory, step, *a, **k):
        frames.append(step)
        return real(directory, step, *a, **k)

    monkeypatch.setattr(session, "save_checkpoint", spy)
    cfg = _smoke(**{"league.total_frames": 2000, "run.checkpoint_every_frames": 1000})
    s = Trainer.create(cfg, tmp_path / "r", quiet=True).run()
    assert frames[-1] == s.total_frames and len(frames) == len(set(frames)) >= 2


def test_config_changes_ignores_version_differences_and_the_allowed_keys():
    from poem import configtools
    from poem.train.resume import config_changes

    cfg = _smoke()
    saved = configtools.to_dict(cfg)
    assert config_changes(saved, cfg) == []
    older = {**saved, "league": {k: v for k, v in saved["league"].items() if k != "elo_k"}}
    assert config_changes(older, cfg) == []  # a key added since: its default
    newer = {**saved, "run": {**saved["run"], "some_future_option": 3}}
    assert config_changes(newer, cfg) == []  # a key this version does not know: skipped
    other = {**saved, "league": {**saved["league"], "elo_k": 99.0, "total_frames": 1}}
    assert config_changes(other, cfg) == ["league.elo_k"]  # the budget may change


def test_a_run_whose_setup_fails_leaves_no_directory_behind(tmp_path, monkeypatch):
    """Setup failing after the run directory was made (here: the executor) removes it again,
    so that the same --out can be used at once; a run with a checkpoint is never removed."""
    import poem.train.loop as loop_mod
    import poem.train.session as session

    def broken(*a, **k):
        raise RuntimeError("no executor today")

    monkeypatch.setattr(session, "make_executor", broken)
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="no executor today"):
        loop_mod.Trainer.create(experiment.resolve("smoke"), out)
    assert not out.exists()
    mine = tmp_path / "mine"  # an empty directory the user made is kept (and left empty)
    mine.mkdir()
    with pytest.raises(RuntimeError, match="no executor today"):
        loop_mod.Trainer.create(experiment.resolve("smoke"), mine)
    assert mine.is_dir() and not any(mine.iterdir())
    monkeypatch.undo()
    loop_mod.Trainer.create(experiment.resolve("smoke"), out).close()
    assert (out / "config.yaml").exists()
    # the check itself keeps a directory that holds a checkpoint
    from poem.store.rundir import RunDir

    rd = RunDir.open(out)
    (rd.checkpoints_dir / "ckpt-000000000001").mkdir()
    assert rd.discard_unstarted() is False and out.exists()


@pytest.mark.parametrize(
    "mode",
    [
        "copy",
        pytest.param("clear", marks=pytest.mark.slow),
        pytest.param("keep", marks=pytest.mark.slow),
    ],
)
def test_inheritance_gives_the_recipient_the_replay_its_mode_says(tmp_path, monkeypatch, mode):
    from poem.train import loop

    cfg = _smoke(
        **{
            "league.total_frames": 4000,
            "league.evolution.threshold": 0.99,
            "league.inherit_replay": mode,
        }
    )
    trainer = Trainer.create(cfg, tmp_path / "r", quiet=True)
    seen = []
    real_copies = loop.network_copies

    def spy(events):
        recipients, donors = real_copies(events)
        if len(recipients) and not seen:
            seen.append(
                (recipients, donors, trainer.replay.sizes, trainer.replay._buf["obs"].copy())
            )
        return recipients, donors

    monkeypatch.setattr(loop, "network_copies", spy)
    real_evolve = trainer._evolve

    def evolve_then_look():
        had = bool(seen)
        out = real_evolve()
        if seen and not had:
            seen.append((trainer.replay.sizes, trainer.replay._buf["obs"].copy()))
        return out

    monkeypatch.setattr(trainer, "_evolve", evolve_then_look)
    trainer.run()
    assert len(seen) == 2, "no inheritance happened"
    (recipients, donors, sizes, obs), (sizes_after, obs_after) = seen
    for r, d in zip(recipients, donors, strict=True):
        n = {"copy": sizes[d], "clear": 0, "keep": sizes[r]}[mode]
        assert sizes_after[r] == n
        source = {"copy": obs[d], "clear": obs[r], "keep": obs[r]}[mode]
        np.testing.assert_array_equal(obs_after[r, :n], source[:n])


@pytest.mark.slow
def test_a_batch_of_runs_continues_where_it_stopped_and_trains_no_run_twice(tmp_path, capsys):
    out = tmp_path / "batch"
    sets = ["league.total_frames=3000", "run.checkpoint_every_frames=1000"]
    done = Trainer.create(
        _smoke(**dict(s.split("=") for s in sets)), out / "run-000", quiet=True
    ).run()
    assert done.total_frames >= 3000
    # run 1 was interrupted after its first checkpoint
    cfg1 = _smoke(**dict(s.split("=") for s in sets), **{"run.seed": 1})
    part = Trainer.create(cfg1, out / "run-001", quiet=True, max_frames=1000).run()
    assert part.total_frames < 3000
    rows0, rows1 = _matches(out / "run-000"), _matches(out / "run-001")
    ckpts0 = sorted(p.name for p in (out / "run-000" / "checkpoints").iterdir())
    argv = ["train", "--preset", "smoke", "--runs", "3", "--out", str(out), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "continuing" in err and str(out / "run-002") in err
    # run 0 was finished: untouched; run 1 went on from its checkpoint; run 2 is new
    assert _matches(out / "run-000") == rows0
    assert sorted(p.name for p in (out / "run-000" / "checkpoints").iterdir()) == ckpts0
    after1 = _matches(out / "run-001")
    assert [r[0] for r in after1] == list(range(len(after1))) and len(after1) > len(rows1)
    for run in ("run-001", "run-002"):
        assert _last_checkpoint_counters(out / run)["total_frames"] >= 3000
    # the same command with another config is refused, naming the key
    assert main([*argv, "--set", "hparams.discount=0.9"]) == 2
    assert "hparams.discount" in capsys.readouterr().err
