"""The typed analysis results read back from their JSON: round trips, and malformed documents
named (evaluation.json, shapley.json, ablation.json, study.json)."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from poem.analysis.ablation import AblationResult
from poem.analysis.body_game import ShapleyAnalysis
from poem.analysis.evaluate import RunEvaluation
from poem.analysis.study import Study
from poem.errors import UserError
from tests.analysis import samples

TYPES = {
    "evaluation": (RunEvaluation, samples.evaluation),
    "shapley": (ShapleyAnalysis, samples.shapley),
    "ablation": (AblationResult, samples.ablation),
    "study": (Study, samples.study),
}


def _through_json(doc: dict) -> dict:
    return json.loads(json.dumps(doc))


@pytest.mark.parametrize("kind", list(TYPES))
def test_from_json_of_to_json_round_trips(kind):
    cls, make = TYPES[kind]
    result = make()
    doc = _through_json(result.to_json())
    back = cls.from_json(doc)
    assert type(back) is cls
    assert _through_json(back.to_json()) == doc
    if kind in ("evaluation", "study"):  # (no arrays: dataclass equality)
        assert back == result


def test_evaluation_keeps_its_rows_typed():
    ev = RunEvaluation.from_json(_through_json(samples.evaluation().to_json()))
    assert ev.top_body_improving.id == 3 and ev.top_body_improving.subpop == "body_improving"
    assert [a.elo for a in ev.agents] == sorted((a.elo for a in ev.agents), reverse=True)
    assert ev.evolved_vs_fixed.x.agent_id == 3 and ev.evolved_vs_fixed.y.body_id == "b1b1"
    assert ev.transplant_vs_population.n_matches == 40
    assert [p.x for p in ev.transplant_vs_population.pairs] == [2, 2, 3, 3]
    # per-match arrays are not in evaluation.json: a head-to-head read back has none
    assert ev.evolved_vs_fixed.x_side_a.size == 0 and ev.evolved_vs_fixed.x_side_a_matches == 10


def test_shapley_nulls_are_unbounded_and_the_reduced_result_is_rebuilt():
    sh = samples.shapley(n_unchanged=5)
    doc = _through_json(sh.to_json())
    assert doc["stderr"][0] is None and doc["ci_low"][0] is None
    back = ShapleyAnalysis.from_json(doc)
    assert math.isinf(back.stderr[0]) and math.isinf(back.sampling_stderr[0])
    assert back.ci_low[0] == -math.inf and back.ci_high[0] == math.inf
    np.testing.assert_array_equal(back.values, sh.values)
    np.testing.assert_array_equal(back.unchanged, [False] * 20 + [True] * 5)
    np.testing.assert_array_equal(back.result.values, sh.result.values)
    np.testing.assert_array_equal(back.result.stderr, sh.result.stderr)
    assert back.result.dof == sh.result.dof and back.result.n_evaluations == 1200
    assert back.ranking() == sh.ranking() == doc["ranking"]


def test_older_files_without_the_draw_credit():
    """shapley.json files written before settings.draw_value counted a draw as ½; an
    ablation.json without it has the credit inferred from a curve's counts."""
    doc = _through_json(samples.shapley().to_json())
    del doc["settings"]["draw_value"], doc["game_value"]
    sh = ShapleyAnalysis.from_json(doc)
    assert sh.draw_value == 0.5 and "0.5 of a win" in sh.to_json()["game_value"]
    ab = samples.ablation()
    assert ab.draw_value == 0.0
    doc = _through_json(ab.to_json())
    del doc["settings"]["draw_value"]
    assert AblationResult.from_json(doc).draw_value == 0.0  # win_rate = wins / n
    c = doc["curves"]["magnitude"]
    c["win_rate"] = [(w + 0.5 * d) / 20 for w, d in zip(c["wins"], c["draws"], strict=True)]
    doc["curves"] = {"magnitude": c}
    assert AblationResult.from_json(doc).draw_value == 0.5


def _set(path: str, value):
    """A change of the document: the value at dotted ``path`` (``a.b[2].c``) set, or deleted
    for ``...``."""

    def change(doc):
        *parents, last = path.replace("[", ".").replace("]", "").split(".")
        node = doc
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node[p]
        key = int(last) if isinstance(node, list) else last
        if value is ...:
            del node[key]
        else:
            node[key] = value

    return change


MALFORMED = [
    ("evaluation", _set("elo", ...), r"evaluation.json: key 'elo' is missing"),
    (
        "evaluation",
        _set("evolved_vs_fixed.x.agent", "a"),
        r"evaluation.json: evolved_vs_fixed.x.agent must be an integer, got 'a'",
    ),
    (
        "evaluation",
        _set("transplant_vs_all_fixed[1].wins", 3.5),
        r"transplant_vs_all_fixed\[1\].wins must be an integer",
    ),
    ("evaluation", _set("evolved_vs_fixed.wins", 10), r"evolved_vs_fixed.n_matches is 20, but"),
    ("evaluation", _set("elo[2].subpop", "x"), r"elo\[2\].subpop must be one of body_fixed"),
    ("evaluation", _set("body.relative.width", "wide"), r"body.relative must be an object of"),
    (
        "evaluation",
        _set("transplant_vs_population.pairs[0]", [1]),
        r"transplant_vs_population.pairs\[0\] must be a JSON object, got a list",
    ),
    ("evaluation", _set("elo", []), r"evaluation.json: elo is empty"),
    ("shapley", _set("stderr", [0.1] * 24), r"shapley.json: stderr must have 25 entries, got 24"),
    ("shapley", _set("settings.method", ...), r"key 'settings.method' is missing"),
    ("shapley", _set("players", ["nope"]), r"players holds parameters that are not in names"),
    ("shapley", _set("values", "high"), r"shapley.json: values must be a list, got 'high'"),
    (
        "ablation",
        _set("curves.magnitude.win_rate", ["no"] * 26),
        r"ablation.json: curves.magnitude.win_rate must be a list of numbers",
    ),
    ("ablation", _set("curves.magnitude.wins", [1]), r"curves.magnitude.wins must have 26 entries"),
    ("ablation", _set("curves.magnitude.order", ["a"] * 25), r"magnitude.order is not an order"),
    ("ablation", _set("settings.agent", ...), r"key 'settings.agent' is missing"),
    (
        "study",
        _set("runs[1].evolved_vs_fixed.win_rate", ...),
        r"study.json: key 'runs\[1\].evolved_vs_fixed.win_rate' is missing",
    ),
    ("study", _set("runs", []), r"study.json: runs is empty"),
    ("study", _set("runs[0].top_elo_is_body_improving", 1), r"must be true or false, got 1"),
]


@pytest.mark.parametrize(("kind", "change", "message"), MALFORMED)
def test_from_json_of_a_malformed_document_names_what_is_wrong(kind, change, message):
    cls, make = TYPES[kind]
    doc = copy.deepcopy(_through_json(make().to_json()))
    change(doc)
    with pytest.raises(UserError, match=message):
        cls.from_json(doc)


@pytest.mark.parametrize("kind", list(TYPES))
def test_from_json_of_something_else_names_the_source(kind):
    cls, _ = TYPES[kind]
    with pytest.raises(UserError, match=r"^/runs/a/x.json: the document must be a JSON object"):
        cls.from_json([1, 2], source="/runs/a/x.json")
    with pytest.raises(UserError, match=r"^/runs/a/x.json: key '\w+' is missing"):
        cls.from_json({}, source="/runs/a/x.json")
