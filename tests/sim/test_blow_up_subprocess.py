"""A diverged physics state never crashes the process (issue 20).

mujoco 4.1.0 segfaults in box-capsule collision detection when a capsule's pose is NaN, which
is what stepping a diverged state with MuJoCo's automatic reset disabled leads to. Each case
runs in a subprocess so that a crash fails its test instead of killing the suite.
"""

import subprocess
import sys
import textwrap

import pytest

# The reproduction: the sumo model, a NaN or huge qvel, plain mj_step substeps.
SUMO_ENV_MJ_STEP = """
import mujoco, numpy as np
from poem.sim import SumoEnv
from poem.sim.arena import SumoConfig
env = SumoEnv(config=SumoConfig(max_steps=50)); env.reset(seed=0)
env.data.qvel[:] = {value}
for _ in range(5):
    mujoco.mj_step(env.model, env.data)
print("survived")
"""

SUMO_ENV_STEP = """
import numpy as np
from poem.sim import SumoEnv
from poem.sim.arena import SumoConfig
env = SumoEnv(config=SumoConfig(max_steps=50)); env.reset(seed=0)
env.data.qvel[:] = {value}
_, rew, term, _, info = env.step({{a: np.zeros(8) for a in env.agents}})
assert info["player_0"]["unstable"] and term["player_0"], info
assert info["player_0"]["outcome"] == "draw" and info["player_0"]["reason"] == "unstable"
print("survived")
"""

MATCH_BATCH_STEP = """
import numpy as np
from poem.genotype import ant_genotype
from poem.sim import rules
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
g = ant_genotype()
mb = MatchBatch(3, SumoConfig(max_steps=50))
mb.reset([0, 1, 2], [g] * 3, [g] * 3, [0, 1, 2])
mb._qvel[0] = {value}
mb._qpos[2, mb.layout.free_qpos[0] + 3:mb.layout.free_qpos[0] + 7] = np.nan
res = mb.step(np.zeros((3, 2, 8)))
assert res.unstable.tolist() == [True, False, True], res.unstable
assert (res.reason[[0, 2]] == rules.UNSTABLE).all() and np.isfinite(res.obs).all()
for _ in range(20):  # the healthy match goes on, the blown-up ones are not stepped again
    res = mb.step(np.zeros((3, 2, 8)))
assert mb.active.tolist() == [False, True, False] and mb.n_unstable == 2
mb.reset([0, 2], [g] * 2, [g] * 2, [3, 4])  # a reused slot starts with clean counters
for _ in range(20):
    res = mb.step(np.zeros((3, 2, 8)))
    assert not res.unstable.any(), res.unstable
assert mb.n_unstable == 2
print("survived")
"""


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("value", ["np.nan", "1e9", "np.inf"])
@pytest.mark.parametrize(
    "script",
    [SUMO_ENV_MJ_STEP, SUMO_ENV_STEP, MATCH_BATCH_STEP],
    ids=["mj_step", "SumoEnv.step", "MatchBatch.step"],
)
def test_diverged_state_is_survived(script, value):
    proc = _run(script.format(value=value))
    assert proc.returncode == 0, (
        f"exit status {proc.returncode} (-11/139: segfault)\n{proc.stderr[-2000:]}"
    )
    assert "survived" in proc.stdout
