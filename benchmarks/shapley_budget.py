"""Shapley estimator error vs evaluation budget on a 25-player game with known values.

The game mimics paper §3.2 / Appendix 8: 25 players (body-parameter changes), v(S) a win rate
around 0.5 built from Harsanyi dividends (additive, pairwise, triple and one 5-way term), so its
Shapley values are known in closed form, φ_i = Σ_{T ∋ i} d_T / |T|. The noisy variant adds
Gaussian noise of standard deviation √(0.25/m) to every evaluated row, like a win rate estimated
from m matches (the paper uses m = 1000), and passes that noise level as ``noise_std``.

For each method ("permutation", "antithetic", "kernel"), budget and seed it records the RMSE
over players of the estimate against the true values, the RMS reported stderr, and the
coverage of the 95% interval ``ShapleyResult.interval`` (values ± t_dof·stderr). Writes
``shapley_budget.json`` and ``shapley_budget.png`` (log-log) under ``--out`` and prints one
JSON object with the figures as its last line.

    python benchmarks/shapley_budget.py            # full: 8 budgets, 20 seeds
    python benchmarks/shapley_budget.py --quick    # 5 budgets, 5 seeds (a few seconds)
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from poem.analysis.shapley import METHODS, estimate_shapley  # noqa: E402

N_PLAYERS = 25
FULL_BUDGETS = (100, 200, 500, 1000, 2000, 5000, 10000, 20000)
QUICK_BUDGETS = (100, 500, 2000, 5000, 20000)


def make_game(
    seed: int = 7,
) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray, dict[tuple[int, ...], float]]:
    """The 25-player interaction game: (value_fn, φ (25,), Harsanyi dividends)."""
    n = N_PLAYERS
    rng = np.random.default_rng(seed)
    dividends: dict[tuple[int, ...], float] = {}
    for i in range(n):
        dividends[(i,)] = float(rng.uniform(-0.005, 0.02))
    perm = rng.permutation(n)
    for k in range(0, n - 1, 2):
        dividends[tuple(sorted((int(perm[k]), int(perm[k + 1]))))] = float(rng.uniform(-0.02, 0.02))
    dividends[tuple(sorted((int(perm[-1]), int(perm[0]))))] = 0.01
    for _ in range(10):
        t = tuple(sorted(int(x) for x in rng.choice(n, size=3, replace=False)))
        dividends[t] = dividends.get(t, 0.0) + float(rng.uniform(-0.03, 0.03))
    dividends[(0, 5, 10, 15, 20)] = 0.05
    sets = list(dividends)
    members = np.zeros((len(sets), n))
    for row, t in enumerate(sets):
        members[row, list(t)] = 1.0
    sizes = members.sum(axis=1)
    d = np.array([dividends[t] for t in sets])
    phi = (members * (d / sizes)[:, None]).sum(axis=0)

    def value_fn(coalitions: np.ndarray) -> np.ndarray:
        contained = (coalitions.astype(np.float64) @ members.T) == sizes  # (k, n_sets)
        return 0.5 + contained @ d

    return value_fn, phi, dividends


def noisy(
    value_fn: Callable[[np.ndarray], np.ndarray], sigma: float, seed: int
) -> Callable[[np.ndarray], np.ndarray]:
    """value_fn plus i.i.d. N(0, σ²) noise per evaluated row, from its own seeded Generator."""
    rng = np.random.default_rng(seed)

    def noisy_fn(coalitions: np.ndarray) -> np.ndarray:
        return value_fn(coalitions) + rng.normal(0.0, sigma, coalitions.shape[0])

    return noisy_fn


def run(budgets: tuple[int, ...], n_seeds: int, matches: int) -> dict:
    """All (game, method, budget) cells, aggregated over seeds."""
    value_fn, phi, _ = make_game()
    sigma = math.sqrt(0.25 / matches)
    cells = []
    for game in ("noiseless", "noisy"):
        for method in METHODS:
            for budget in budgets:
                sq_err, sq_se, covered, n_eval, failed = [], [], [], [], 0
                t0 = time.perf_counter()
                for seed in range(n_seeds):
                    fn = value_fn if game == "noiseless" else noisy(value_fn, sigma, 1000 + seed)
                    try:
                        res = estimate_shapley(
                            fn,
                            N_PLAYERS,
                            budget=budget,
                            method=method,
                            seed=seed,
                            noise_std=sigma if game == "noisy" else None,
                        )
                    except ValueError:  # e.g. a singular kernel regression at a tiny budget
                        failed += 1
                        continue
                    err = res.values - phi
                    sq_err.append(np.mean(err**2))
                    sq_se.append(np.mean(res.stderr**2))
                    low, high = res.interval(0.95)  # Student-t on res.dof degrees of freedom
                    covered.append(np.mean((low - 1e-12 <= phi) & (phi <= high + 1e-12)))
                    n_eval.append(res.n_evaluations)
                ok = len(sq_err) > 0
                cells.append(
                    {
                        "game": game,
                        "method": method,
                        "budget": budget,
                        "n_evaluations": int(max(n_eval)) if ok else None,
                        "rmse": float(np.sqrt(np.mean(sq_err))) if ok else None,
                        "rms_stderr": float(np.sqrt(np.mean(sq_se))) if ok else None,
                        "coverage_95": float(np.mean(covered)) if ok else None,
                        "n_seeds_ok": len(sq_err),
                        "n_seeds_failed": failed,
                        "seconds": time.perf_counter() - t0,
                    }
                )
    return {
        "n_players": N_PLAYERS,
        "budgets": list(budgets),
        "n_seeds": n_seeds,
        "matches_per_value": matches,
        "noise_std": sigma,
        "true_phi": phi.tolist(),
        "cells": cells,
    }


def plot(result: dict, path: Path) -> None:
    """Log-log RMSE (solid) and RMS stderr (dashed) vs budget, one panel per game."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colors = dict(zip(METHODS, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for ax, game in zip(axes, ("noiseless", "noisy"), strict=True):
        for method in METHODS:
            cells = [
                c
                for c in result["cells"]
                if c["game"] == game and c["method"] == method and c["rmse"] is not None
            ]
            x = [c["n_evaluations"] for c in cells]
            ax.loglog(x, [c["rmse"] for c in cells], "o-", color=colors[method], label=method)
            ax.loglog(x, [c["rms_stderr"] for c in cells], "--", color=colors[method], alpha=0.6)
        b = np.array(result["budgets"], dtype=float)
        ax.loglog(
            b, 0.01 * np.sqrt(b[0] / b), ":", color="gray", label=r"$\propto 1/\sqrt{budget}$"
        )
        title = (
            "noiseless"
            if game == "noiseless"
            else (f"noisy (σ = {result['noise_std']:.4f}, m = {result['matches_per_value']})")
        )
        ax.set_title(f"{result['n_players']}-player game, {title}")
        ax.set_xlabel("coalition evaluations (budget)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMSE of Shapley estimate (solid); RMS stderr (dashed)")
    axes[0].legend()
    fig.suptitle(f"Shapley estimator error vs budget ({result['n_seeds']} seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 budgets, 5 seeds (< 60 s)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/out"), help="output folder")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell (20; quick 5)")
    parser.add_argument("--matches", type=int, default=1000, help="m matches per noisy value")
    args = parser.parse_args(argv)
    budgets = QUICK_BUDGETS if args.quick else FULL_BUDGETS
    n_seeds = args.seeds if args.seeds is not None else (5 if args.quick else 20)
    t0 = time.perf_counter()
    result = run(budgets, n_seeds, args.matches)
    result["quick"] = bool(args.quick)
    result["wall_seconds"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    json_path, png_path = args.out / "shapley_budget.json", args.out / "shapley_budget.png"
    json_path.write_text(json.dumps(result, indent=2))
    plot(result, png_path)

    print(f"{'game':<10} {'method':<12} {'budget':>7} {'n_eval':>7} {'RMSE':>10} "
          f"{'RMS se':>10} {'cover95':>8}")  # fmt: skip
    for c in result["cells"]:
        if c["rmse"] is None:
            print(f"{c['game']:<10} {c['method']:<12} {c['budget']:>7}  (failed)")
            continue
        print(
            f"{c['game']:<10} {c['method']:<12} {c['budget']:>7} {c['n_evaluations']:>7} "
            f"{c['rmse']:>10.2e} {c['rms_stderr']:>10.2e} {c['coverage_95']:>8.3f}"
        )
    summary = {
        "json": str(json_path),
        "png": str(png_path),
        "quick": result["quick"],
        "n_seeds": n_seeds,
        "wall_seconds": round(result["wall_seconds"], 2),
        "rmse": {
            game: {
                method: {
                    str(c["budget"]): c["rmse"]
                    for c in result["cells"]
                    if c["game"] == game and c["method"] == method
                }
                for method in METHODS
            }
            for game in ("noiseless", "noisy")
        },
    }
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
