"""Property-based bad input: from_dict and the scenario/run config give one-line errors naming the field."""

import copy
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tame_warp.config import config_from_words
from tame_warp.morphology import MorphologyError, cheetah, parse_body
from tame_warp.scenarios import ConfigError

GOOD = cheetah().to_dict()
FIELDS = ["parent", "extent", "radius", "attachment", "joint"]
junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=5), st.just(float("nan")), st.just(float("inf")), st.just(-1e300),
    st.integers(-10**6, 10**6), st.lists(st.integers(), max_size=4), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(node=st.integers(0, len(GOOD["nodes"]) - 1), field=st.sampled_from(FIELDS), value=junk)
def test_from_dict_rejects_or_accepts_cleanly(node, field, value):
    data = copy.deepcopy(GOOD)
    data["nodes"][node][field] = value
    try:
        body = parse_body(data)
    except MorphologyError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(("node", "body")), msg
        return
    # accepted: then it must be a sane body
    assert all(math.isfinite(v) for n in body.nodes for v in n.extent)


@pytest.mark.parametrize(
    "mutate,needle",
    [
        (lambda d: d["nodes"][3].update(parent=7), "node 3.parent"),  # parent after child (cycle-like)
        (lambda d: d["nodes"][0].update(parent=0), "node 0.parent"),
        (lambda d: d["nodes"][2].update(radius=float("nan")), "node 2.radius"),
        (lambda d: d["nodes"][1].update(extent=[0, 0]), "node 1.extent"),
        (lambda d: d.update(scenario="5d"), "body.scenario"),
        (lambda d: d.update(nodes=[]), "body.nodes"),
        (lambda d: d["nodes"][1]["joint"].update(gear=1e9), "node 1"),
    ],
)
def test_from_dict_names_the_field(mutate, needle):
    data = copy.deepcopy(GOOD)
    mutate(data)
    with pytest.raises(MorphologyError) as exc:
        parse_body(data)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


KEYS = ["generations", "population", "episodes", "seed", "lr", "epochs", "rollout.steps", "physics.timestep",
        "morphology.max_nodes", "terrain.max_height", "algo", "scenario", "backend", "nonsense_key"]
VALUES = st.one_of(st.integers(-10**9, 10**9), st.floats(allow_nan=True, allow_infinity=True), st.text(
    alphabet="abcxyz-_.0123456789", min_size=1, max_size=8), st.sampled_from(["null", "true", "[1,2]", "nan", "inf"]))


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(KEYS), value=VALUES)
def test_run_config_overrides_fail_with_one_line(key, value):
    word = f"{key}={value}"
    try:
        config_from_words([word])
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg and key in msg, msg
