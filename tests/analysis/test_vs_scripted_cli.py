"""`poem scripted RUN`: a run's agents against the scripted opponents."""

import json
import shutil

from poem.cli import main as poem_main


def test_cli_scripted_kinds_match_the_module():
    from poem.cli import analysis as cli_analysis
    from poem.sim.scripted import SCRIPTED

    assert cli_analysis.SCRIPTED == SCRIPTED


def test_poem_scripted_writes_rates_for_the_chosen_agents(smoke_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    assert (
        poem_main(
            [
                "scripted",
                str(run),
                "--agents",
                "0",
                "3",
                "--matches",
                "2",
                "--kinds",
                "standing",
                "charger",
                "--quiet",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "vs standing" in out and "vs charger" in out
    data = json.loads((run / "scripted.json").read_text())
    assert set(data["agents"]) == {"0", "3"}
    for per_kind in data["agents"].values():
        assert set(per_kind) == {"standing", "charger"}
        for e in per_kind.values():
            assert e["n"] == 2 and abs(e["win"] + e["draw"] + e["loss"] - 1) < 1e-9
            # why each match ended, split by the agent's result: the splits add up to the
            # totals and to each result's count, and a time-out is always a draw
            by = e["reasons_by_result"]
            for reason, count in e["reasons"].items():
                assert sum(d.get(reason, 0) for d in by.values()) == count
            for result in ("win", "draw", "loss"):
                assert sum(by[result].values()) == round(e[result] * e["n"])
            assert "timeout" not in by["win"] and "timeout" not in by["loss"]
    assert poem_main(["scripted", str(run), "--agents", "99", "--quiet"]) == 2
    assert "99" in capsys.readouterr().err


def test_vs_scripted_reports_progress_match_by_match(smoke_run):
    from poem.analysis.runs import load_run
    from poem.analysis.vs_scripted import vs_scripted

    run = load_run(smoke_run)
    seen: list[int] = []
    vs_scripted(
        run.policy,
        [0, 1],
        run.config.sumo,
        kinds=["standing"],
        n_matches=3,
        batch_size=4,
        progress=seen.append,
    )
    assert sum(seen) == 6 and all(k >= 1 for k in seen)
