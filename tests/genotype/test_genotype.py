import json
import math

import numpy as np
import pytest

from poem.genotype import (
    ANT_PARAMETER_NAMES,
    ant_genotype,
    body_id,
    bug_genotype,
    dumps,
    hybrid,
    inherit,
    load,
    loads,
    mutate,
    relative_change,
    sample_uniform,
    save,
)


def test_ant_has_25_named_parameters_in_documented_order():
    g = ant_genotype()
    assert g.n_parameters == 25
    assert ANT_PARAMETER_NAMES[0] == "torso.radius"
    assert ANT_PARAMETER_NAMES[1:4] == (
        "upper_leg.radius",
        "upper_leg.length",
        "upper_leg.joint_limit",
    )
    assert ANT_PARAMETER_NAMES[-1] == "knee.parent_rotation"
    assert len(set(ANT_PARAMETER_NAMES)) == 25
    # Tables 1 and 2 of the paper
    assert g.get("torso.radius") == 0.2
    assert g.get("lower_leg.length") == 0.56
    assert g.get("front_hip.parent_rotation") == pytest.approx(3 * math.pi / 4)
    assert g.get("rear_hip.parent_rotation") == pytest.approx(math.pi / 4)
    assert g.get("knee.parent_rotation") == pytest.approx(-math.pi / 2)
    assert g.get("knee.x_rotation") == pytest.approx(math.pi / 4)


def test_vector_round_trip():
    g = ant_genotype()
    v = g.to_vector()
    assert v.shape == (25,)
    assert np.array_equal(g.from_vector(v).to_vector(), v)
    assert g.from_vector(v) == g


def test_bounds_are_ten_percent_and_handle_negative_and_zero():
    g = ant_genotype()
    lo, hi = g.bounds
    assert np.all(lo <= hi)
    i = g.index("knee.parent_rotation")  # -pi/2
    assert lo[i] == pytest.approx(-math.pi / 2 * 1.1)
    assert hi[i] == pytest.approx(-math.pi / 2 * 0.9)
    j = g.index("knee.y_rotation")  # 0
    assert lo[j] == hi[j] == 0.0
    k = g.index("torso.radius")
    assert (lo[k], hi[k]) == pytest.approx((0.18, 0.22))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros(24), "expected \\(25,\\)"),
        (np.full(25, np.nan), "torso.radius"),
    ],
)
def test_from_vector_rejects_bad_vectors(bad, match):
    with pytest.raises(ValueError, match=match):
        ant_genotype().from_vector(bad)


def test_out_of_bounds_value_names_parameter_value_and_bound():
    g = ant_genotype()
    v = g.to_vector()
    v[g.index("upper_leg.length")] = 0.5
    with pytest.raises(ValueError, match=r"upper_leg.length.*0.5.*bounds \[0.252"):
        g.from_vector(v)


def test_unknown_parameter_name():
    with pytest.raises(ValueError, match="unknown parameter 'knee.colour'"):
        ant_genotype().replace(**{"knee.colour": 1.0})


def test_sample_uniform_within_bounds_and_covers_range():
    g = ant_genotype()
    rng = np.random.default_rng(0)
    samples = np.stack([sample_uniform(g, rng).to_vector() for _ in range(400)])
    lo, hi = g.bounds
    assert np.all(samples >= lo) and np.all(samples <= hi)
    live = hi > lo
    # uniform: the mean of each live parameter is near the reference value
    frac = (samples[:, live] - lo[live]) / (hi[live] - lo[live])
    assert np.all(np.abs(frac.mean(axis=0) - 0.5) < 0.06)
    assert np.all(frac.min(axis=0) < 0.05) and np.all(frac.max(axis=0) > 0.95)
    assert np.all(samples[:, ~live] == 0.0)


def test_mutation_is_multiplicative_and_capped():
    g = ant_genotype()
    rng = np.random.default_rng(1)
    child = mutate(g, rng, m=0.01)
    ratio = child.to_vector()[g.reference != 0] / g.reference[g.reference != 0]
    assert np.all(np.abs(ratio - 1) <= 0.01 + 1e-12)
    assert np.any(ratio != 1.0)
    # many mutations never leave the caps; zero stays zero
    x = g
    for _ in range(2000):
        x = mutate(x, rng, m=0.05)
    lo, hi = g.bounds
    v = x.to_vector()
    assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    assert v[g.index("knee.y_rotation")] == 0.0
    # after long drift some parameters sit at their caps
    assert np.any(np.isclose(v, lo) | np.isclose(v, hi))


def test_mutation_deterministic_with_generator():
    g = ant_genotype()
    a = mutate(g, np.random.default_rng(5))
    b = mutate(g, np.random.default_rng(5))
    assert a == b


def test_inherit_copies_donor_body():
    g = ant_genotype()
    donor = sample_uniform(g, np.random.default_rng(2))
    assert inherit(g, donor) == donor
    with pytest.raises(ValueError, match="different graphs"):
        inherit(g, bug_genotype())


def test_hybrid_takes_subset_from_evolved():
    g = ant_genotype()
    evolved = sample_uniform(g, np.random.default_rng(3))
    h = hybrid(g, evolved, ["knee.scale", "torso.radius"])
    v, vo, ve = h.to_vector(), g.to_vector(), evolved.to_vector()
    for i, name in enumerate(g.parameter_names):
        assert v[i] == (ve[i] if name in ("knee.scale", "torso.radius") else vo[i])
    mask = np.zeros(25, bool)
    assert hybrid(g, evolved, mask) == g
    assert hybrid(g, evolved, ~mask) == evolved
    with pytest.raises(ValueError, match="shape"):
        hybrid(g, evolved, np.zeros(3, bool))


def test_relative_change():
    g = ant_genotype()
    h = g.replace(**{"torso.radius": 0.22})
    rc = relative_change(h)
    assert rc[0] == pytest.approx(0.1)
    assert np.all(rc[1:] == 0)


def test_json_round_trip_and_hash(tmp_path):
    g = sample_uniform(ant_genotype(), np.random.default_rng(4))
    g2 = loads(dumps(g))
    assert g2 == g
    assert body_id(g2) == body_id(g)
    assert body_id(g) != body_id(ant_genotype())
    assert json.loads(dumps(g))["schema_version"] == 1
    p = tmp_path / "g.json"
    save(g, p)
    assert load(p) == g


@pytest.mark.parametrize(
    "text, match",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        ('{"schema_version": 99}', "schema_version 99"),
        ('{"schema_version": 1, "nodes": []}', "missing field"),
    ],
)
def test_malformed_json_is_a_clear_value_error(text, match):
    with pytest.raises(ValueError, match=match):
        loads(text)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["edges"][0].__setitem__("reflection", "false"), r"edges\[0\].reflection"),
        (lambda d: d["nodes"][1].__setitem__("radius", "0.08"), r"nodes\[1\].radius: expected"),
        (lambda d: d["nodes"][1].__setitem__("radius", True), r"nodes\[1\].radius"),
        (lambda d: d["edges"][1].__setitem__("sclae", 1.0), "unknown field 'sclae'"),
        (lambda d: d.pop("cap"), "missing field 'cap'"),
        (lambda d: d.__setitem__("reference", "1,2"), "reference: expected a JSON list"),
    ],
)
def test_json_fields_of_the_wrong_type_or_unknown_are_named(edit, match):
    d = json.loads(dumps(ant_genotype()))
    edit(d)
    with pytest.raises(ValueError, match=match):
        loads(json.dumps(d))


def test_negative_zero_has_the_body_id_of_zero():
    d = json.loads(dumps(ant_genotype()))
    zero = next(i for i, e in enumerate(d["edges"]) if e["y_rotation"] == 0.0)
    d["edges"][zero]["y_rotation"] = -0.0
    g = loads(json.dumps(d))
    assert g == ant_genotype() and body_id(g) == body_id(ant_genotype())


def test_json_with_out_of_bounds_value_rejected():
    d = json.loads(dumps(ant_genotype()))
    d["nodes"][0]["radius"] = 0.5
    with pytest.raises(ValueError, match="torso.radius"):
        loads(json.dumps(d))


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load(tmp_path / "nope.json")


def test_bug_is_a_different_graph():
    b = bug_genotype()
    assert len(b.edges) == 4 and b.n_parameters == 1 + 6 + 4 * 6
    assert not b.same_graph(ant_genotype())


def test_graph_validation():
    from poem.genotype import Edge, Genotype, Node

    n = (Node("t", "sphere", 0.2), Node("l", "capsule", 0.1, 0.3, 0.5))
    e = Edge("h", "t", "l", 0, 0, 0, 1, 0.5, 0)
    Genotype.create(n, (e,))
    with pytest.raises(ValueError, match="unknown node"):
        Genotype.create(n, (Edge("h", "t", "zz", 0, 0, 0, 1, 0.5, 0),))
    with pytest.raises(ValueError, match="exactly one root"):
        Genotype.create(n, ())
    with pytest.raises(ValueError, match="shape"):
        Genotype.create((Node("t", "cube", 0.2),), ())  # type: ignore[arg-type]
