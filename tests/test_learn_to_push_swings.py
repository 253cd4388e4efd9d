"""``benchmarks/learn_to_push.py --swings``: evaluation-to-evaluation changes against the
evaluations' own binomial noise."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "learn_to_push.py"
spec = importlib.util.spec_from_file_location("learn_to_push", SCRIPT)
ltp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ltp)


@pytest.mark.parametrize("p", [0.0, 0.15, 0.5, 1.0])
def test_binomial_swing_matches_simulated_evaluations(p):
    rng = np.random.default_rng(0)
    x, y = rng.binomial(20, p, (2, 200_000))
    simulated = np.mean(np.abs(x - y)) / 20
    assert ltp.binomial_swing(p, 20) == pytest.approx(simulated, abs=2e-3)


def _arm(name, wins):
    agents = lambda w: {"0": {"standing": {"win": w, "n": 20}}}  # noqa: E731
    return {
        "arm": name,
        "curve": [{"steps": 1000 * i, "agents": agents(w)} for i, w in enumerate(wins)],
    }


def test_swings_counts_from_since_and_names_each_agent(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"arms": [_arm("a", [0.9, 0.0, 0.2, 0.4, 0.2])]}))
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--swings", str(path), "--since", "2000"],
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(out.stdout.strip().splitlines()[-1])["arms"]["a"]["0"]
    assert got["evaluations"] == 3
    assert got["mean_win"] == pytest.approx(0.267, abs=1e-3)
    assert got["mean_abs_change"] == pytest.approx(0.2)
    assert got["noise_only"] == pytest.approx(ltp.binomial_swing(0.8 / 3, 20), abs=1e-3)
