"""Which replay a recipient should learn from after inheritance (issue 17, item 2).

At every inheritance of a run with frequent evolution (the smoke preset with a selection
threshold of 0.999, so that nearly every eligible pair inherits), just before the networks are
copied, the *donor's* critic (which the recipient is about to receive) is scored on

  donor      a batch of the donor's own replay ("copy": what the recipient learns from next)
  recipient  a batch of the recipient's old replay ("keep")

as the mean squared Retrace TD error of the donor's critic against the donor's target networks
(the quantity the critic loss minimises). A mismatch between the inherited networks and the kept
experience shows as a larger error on the recipient's data; the question is whether it is larger
for body-improving recipients, whose old data comes from another body, than for body-fixed ones,
whose data differs only in the policy. ("clear" has no data to score: the recipient learns from
its new experience only.) Then the same run is repeated with each ``league.inherit_replay`` mode
and its mean critic loss over the second half and its throughput are given.

    python benchmarks/inherit_replay.py            # 3 × 40k frames of the smoke preset (≈3 min)
    python benchmarks/inherit_replay.py --quick    # 3 × 8k frames (< 60 s)

The last line of output is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from poem import experiment
from poem.learner import losses
from poem.learner.networks import make_networks
from poem.learner.normalization import normalize
from poem.learner.types import Sequences
from poem.pbt.population import SubPopulation
from poem.train import loop
from poem.train.loop import Trainer

MODES = ("copy", "clear", "keep")


def _config(mode: str, frames: int) -> experiment.ExperimentConfig:
    return experiment.resolve(
        "smoke",
        None,
        [
            f"league.total_frames={frames}",
            "league.evolution.threshold=0.999",
            "league.evolution.eligibility_frames=200",
            "league.evolution.recipient_cooldown_frames=100",
            "league.evolution_interval_frames=400",
            f"league.inherit_replay={mode}",
            "run.log_every_frames=400",
        ],
    )


def _td_error(trainer: Trainer, critic_of: int, data_of: int, rng: np.random.Generator) -> float:
    """Mean squared Retrace TD error of agent ``critic_of``'s critic on a batch of agent
    ``data_of``'s replay (sampled without touching the replay's rate limiter)."""
    replay, state = trainer.replay, trainer.learner
    n = int(replay.sizes[data_of])
    idx = rng.integers(0, n, size=replay.config.batch_size)
    raw = {k: np.asarray(v[data_of, idx]) for k, v in replay._buf.items()}
    agent = jax.tree.map(lambda x: x[critic_of], state)
    cfg = state.config
    obs = normalize(agent.normalizer, raw["obs"])
    seq = Sequences(
        obs=obs,
        action=raw["action"],
        log_prob=raw["log_prob"],
        reward=raw["reward"],
        discount=raw["discount"],
        first=raw["first"].astype(bool),
        mask=raw["mask"].astype(bool),
    )
    nets = make_networks(cfg)
    targets = losses.retrace_targets(
        nets,
        agent.target_actor_params,
        agent.target_critic_params,
        seq,
        jax.random.key(0),
        discount=agent.hparams.discount,
        lambda_=agent.hparams.retrace_lambda,
        reward_scale=cfg.reward_scale,
        num_value_samples=cfg.num_value_samples,
    )
    loss, _ = losses.critic_loss(nets, agent.critic_params, seq, targets.target_tm1)
    return 2.0 * float(loss) / cfg.num_critics  # mean squared error per head


def score_inheritances(frames: int, seed: int = 0) -> dict:
    """Run with ``copy`` and score each inheritance as the module docstring says."""
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer.create(_config("copy", frames), Path(tmp) / "r", quiet=True)
        rng = np.random.default_rng(seed)
        scores: dict[str, list[tuple[float, float]]] = {"body_fixed": [], "body_improving": []}
        real = loop.network_copies

        def scoring(events):
            recipients, donors = real(events)
            for r, d in zip(recipients, donors, strict=True):
                if trainer.replay.sizes[r] and trainer.replay.sizes[d]:
                    sub = trainer.population[int(r)].subpop
                    key = "body_improving" if sub == SubPopulation.BODY_IMPROVING else "body_fixed"
                    scores[key].append(
                        (
                            _td_error(trainer, int(d), int(d), rng),
                            _td_error(trainer, int(d), int(r), rng),
                        )
                    )
            return recipients, donors

        loop.network_copies = scoring
        try:
            trainer.run()
        finally:
            loop.network_copies = real
            trainer.close()
    out = {}
    for key, pairs in scores.items():
        a = np.asarray(pairs).reshape(-1, 2)
        ratio = a[:, 1] / np.maximum(a[:, 0], 1e-12)
        out[key] = {
            "inheritances": len(a),
            "td_error_on_donor_data": round(float(np.median(a[:, 0])), 5),
            "td_error_on_recipient_data": round(float(np.median(a[:, 1])), 5),
            "median_ratio_recipient_over_donor": round(float(np.median(ratio)), 3),
            "share_ratio_above_1": round(float(np.mean(ratio > 1)), 3),
        }
    return out


def run_mode(mode: str, frames: int) -> dict:
    """One run with ``league.inherit_replay = mode``: critic loss over the second half,
    inheritances and frames/s."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r"
        trainer = Trainer.create(_config(mode, frames), path, quiet=True)
        t0 = time.perf_counter()
        summary = trainer.run()
        wall = time.perf_counter() - t0
        trainer.close()
        con = sqlite3.connect(path / "league.sqlite")
        rows = con.execute(
            "select total_frames, value from metrics where name = "
            "'learner/critic_loss' order by total_frames"
        ).fetchall()
        inherited = con.execute(
            "select count(*) from evolution_events where selected = 1"
        ).fetchone()[0]
        con.close()
    late = [v for f, v in rows if f >= frames // 2]
    return {
        "mode": mode,
        "critic_loss_second_half": round(float(np.mean(late)), 5) if late else None,
        "inheritances": int(inherited),
        "frames_per_second": round(summary.total_frames / wall, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--frames", type=int, default=40_000)
    args = p.parse_args()
    frames = 8_000 if args.quick else args.frames
    scores = score_inheritances(frames)
    for key, s in scores.items():
        print(
            f"{key}: {s['inheritances']} inheritances; donor critic's TD error on donor data "
            f"{s['td_error_on_donor_data']:.4g}, on the recipient's data "
            f"{s['td_error_on_recipient_data']:.4g} (median ratio "
            f"{s['median_ratio_recipient_over_donor']:.2f})",
            flush=True,
        )
    modes = [run_mode(m, frames) for m in MODES]
    for m in modes:
        print(
            f"inherit_replay={m['mode']}: critic loss (second half) "
            f"{m['critic_loss_second_half']}, {m['inheritances']} inheritances, "
            f"{m['frames_per_second']:.0f} frames/s",
            flush=True,
        )
    print(
        json.dumps(
            {
                "benchmark": "inherit_replay",
                "frames": frames,
                "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                "scores": scores,
                "modes": modes,
            }
        )
    )


if __name__ == "__main__":
    main()
