"""Property-based bad input: from_dict and the scenario/run config give one-line errors naming the field."""

import contextlib
import copy
import dataclasses
import io
import json
import math
from unittest import mock

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tame_warp import evolve
from tame_warp.config import RunConfig, run_from_words
from tame_warp.morphology import MorphologyError, cheetah, load_json, parse_body
from tame_warp.morphology.validity import first_crossing
from tame_warp.scenarios import ConfigError

GOOD = cheetah().to_dict()
FIELDS = ["parent", "extent", "radius", "attachment", "joint"]
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(-1e300),
    st.integers(-(10**6), 10**6),
    st.lists(st.integers(), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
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


KEYS = [
    "generations",
    "population",
    "episodes",
    "seed",
    "classifier.lr",
    "classifier.epochs",
    "rollout.steps",
    "physics.timestep",
    "morphology.max_nodes",
    "terrain.max_height",
    "algo",
    "scenario",
    "backend",
    "nonsense_key",
]
VALUES = st.one_of(
    st.integers(-(10**9), 10**9),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(alphabet="abcxyz-_.0123456789", min_size=1, max_size=8),
    st.sampled_from(["null", "true", "[1,2]", "nan", "inf"]),
)


def _number(v, lo, hi, integer):
    """v is a number of the key's kind inside [lo, hi]: an int for an int key (not a bool, not
    5.0), any finite int or float for a float key."""
    if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)):
        return False
    return math.isfinite(v) and lo <= v <= hi


# What each key allows, as docs/runs.md's key table and the 2d scenario YAML (the default scenario)
# document it; written out here, not read from the schema, so a range the code gets wrong fails.
# morphology.max_nodes: [1, 64] and at least the 2d YAML's min_nodes, 3.
ALLOWED = {
    "generations": lambda v: _number(v, 0, 100000, True),
    "population": lambda v: _number(v, 1, 30, True),
    "episodes": lambda v: _number(v, 1, 100000, True),
    "seed": lambda v: _number(v, 0, 2**31 - 1, True),
    "classifier.lr": lambda v: _number(v, 1e-8, 10.0, False),
    "classifier.epochs": lambda v: v is None or _number(v, 0, 10000, True),
    "rollout.steps": lambda v: _number(v, 1, 100000, True),
    "physics.timestep": lambda v: _number(v, 1e-5, 0.1, False),
    "morphology.max_nodes": lambda v: _number(v, 3, 64, True),
    "terrain.max_height": lambda v: _number(v, 0.0, 5.0, False),
    "algo": lambda v: v in ("tame", "tamr", "random", "varea", "nge", "nge_prune"),
    "scenario": lambda v: v in ("2d", "3d", "reach", "push", "cheetah"),
    "backend": lambda v: v in ("auto", "native", "mjwarp"),
    "nonsense_key": lambda v: False,
}


def _given(word):
    """The value a word gives, in the documented grammar (Hydra's override parser; README: any
    key can be overridden with key=value). None for a word that grammar cannot read."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        (ov,) = OverridesParser.create().parse_overrides([word])
    except Exception:
        return False, None
    return True, ov.value()


FLOAT_KEYS = ("classifier.lr", "physics.timestep", "terrain.max_height")


def _check_word(key, value):
    """A value the docs allow is taken as given; any other is refused with one line naming the key.
    -> whether it was accepted."""
    word = f"{key}={value}"
    parsed, v = _given(word)
    if parsed and ALLOWED[key](v):
        cfg, sc, _ = run_from_words([word])
        section, _, name = key.partition(".")
        in_scenario = section in ("rollout", "physics", "morphology", "terrain")
        got = getattr(getattr(sc, section), name) if in_scenario else cfg.get(key)
        want_type = float if key in FLOAT_KEYS and v is not None else type(v)
        assert got == v and type(got) is want_type, (word, got)
        return True
    with pytest.raises(ConfigError) as exc:
        run_from_words([word])
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(key + ":"), msg
    return False


# Both sides of every documented edge, and words whose text is a number only once re-read as YAML
EDGES = {
    "generations": [-1, 0, 100000, 100001, 5.0, "'3'"],
    "population": [0, 1, 30, 31],
    "episodes": [0, 1, 100000, 100001],
    "seed": [-1, 0, 2**31 - 1, 2**31],
    "classifier.lr": [9e-9, 1e-8, 10, 10.5, "nan", "inf", "true"],
    "classifier.epochs": [-1, 0, 10000, 10001, "null", 2.0],
    "rollout.steps": [0, 1, 100000, 100001, "007", "'3'", "1_0", 10.0],
    "physics.timestep": [9e-6, 1e-5, 0.1, 0.10001, "'0.01'", "inf"],
    "morphology.max_nodes": [2, 3, 64, 65, "true"],
    "terrain.max_height": [-0.001, -0.0, 0, 5, 5.00001, "'1'"],
    "algo": ["tame", "varea", "nge_prune", "TAME", 1, "null"],
    "scenario": ["2d", "push", "cheetah", "4d", 2],
    "backend": ["native", "mjwarp", "auto", "gpu", "null"],
    "nonsense_key": [1, "x"],
}


@pytest.mark.parametrize("key,value", [(k, v) for k, vs in EDGES.items() for v in vs])
def test_run_config_edges(key, value):
    _check_word(key, value)


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(KEYS), value=st.one_of(VALUES, st.integers(-2, 70), st.floats(-0.01, 0.2)))
def test_run_config_overrides_fail_with_one_line(key, value):
    event("accepted" if _check_word(key, value) else "refused")


# ---- whole-structure fuzzing of the JSON contract ----------------------------------------------
huge = st.one_of(
    st.just(10**400),
    st.just(-(10**400)),
    st.just(1e308),
    st.just(-1e308),
    st.just(float("-inf")),
    st.just(1e-320),
    st.just(2**63),
    st.just(-(2**63)),
)
anything = st.recursive(
    st.one_of(junk, huge),
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(["type", "limit", "gear", "parent", "x"]), inner, max_size=3),
    ),
    max_leaves=6,
)
BODIES = (
    [cheetah().to_dict()]
    + [__import__("bodies").walker(s).to_dict() for s in ("2d", "3d")]
    + [__import__("bodies").arm(s).to_dict() for s in ("reach", "push")]
)


@st.composite
def broken_bodies(draw):
    """A valid body with 1-3 edits: a value replaced by junk/huge/nested junk, a key deleted or
    added, nodes duplicated, dropped or reordered (parents after children, cycles), a parent
    index out of range, the top level replaced."""
    data = copy.deepcopy(draw(st.sampled_from(BODIES)))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["value", "joint", "delete", "add", "nodes", "parent", "top", "extent"]))
        nodes = data.get("nodes") if isinstance(data, dict) else None
        if not isinstance(nodes, list) or not nodes or not all(isinstance(n, dict) for n in nodes):
            op = "top"
        if op == "top":
            data = draw(st.one_of(anything, st.fixed_dictionaries({"scenario": anything, "nodes": anything})))
            break
        i = draw(st.integers(0, len(nodes) - 1))
        node = nodes[i]
        if op == "value":
            node[draw(st.sampled_from(FIELDS))] = draw(st.one_of(anything, huge))
        elif op == "joint":
            j = node.get("joint")
            if isinstance(j, dict):
                j[draw(st.sampled_from(["type", "limit", "gear"]))] = draw(st.one_of(anything, huge))
            else:
                node["joint"] = draw(anything)
        elif op == "extent":
            node["extent"] = draw(st.lists(st.one_of(st.floats(-1e6, 1e6), huge), min_size=0, max_size=4))
        elif op == "delete":
            target = draw(st.sampled_from(["node", "top"]))
            d = node if target == "node" else data
            if d:
                del d[draw(st.sampled_from(sorted(d)))]
        elif op == "add":
            (node if draw(st.booleans()) else data)[draw(st.text(max_size=6))] = draw(anything)
        elif op == "nodes":
            how = draw(st.sampled_from(["dup", "drop", "reverse", "many", "empty"]))
            if how == "dup":
                nodes.insert(i, copy.deepcopy(node))
            elif how == "drop":
                nodes.pop(i)
            elif how == "reverse":
                nodes.reverse()
            elif how == "many":
                nodes.extend(copy.deepcopy(nodes[-1]) for _ in range(70))
            else:
                nodes.clear()
        elif op == "parent":
            node["parent"] = draw(st.one_of(st.integers(-5, len(nodes) + 5), st.just(i), huge))
    return data


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=broken_bodies())
def test_from_dict_structure_fuzz(data):
    """Never an exception other than MorphologyError; its message is one line naming the body or a
    node field; an accepted body round-trips through the JSON contract."""
    try:
        body = parse_body(data)
    except MorphologyError as exc:
        msg = str(exc)
        assert "\n" not in msg and len(msg) < 400 and msg.startswith(("node ", "body")), msg
        event("refused")
        return
    event("accepted")
    assert type(body).from_dict(body.to_dict()).to_dict() == body.to_dict()


@st.composite
def random_geometry(draw):
    """A 2d or 3d tree inside every range of its scenario (at most 3 children a node, lengths
    0.1-0.75) with limbs pointing anywhere and attached anywhere (often at 0 or 1, so siblings
    often share a start point): many have touching centre lines."""
    scen = draw(st.sampled_from(["2d", "3d"]))
    n = draw(st.integers(4, 9))
    nodes, children = [], []
    for i in range(n):
        length = draw(st.floats(0.1, 0.75))
        a, b = draw(st.floats(0, 2 * math.pi)), draw(st.floats(0, math.pi)) if scen == "3d" else math.pi / 2
        ext = [length * math.cos(a) * math.sin(b), length * math.cos(b), length * math.sin(a) * math.sin(b)]
        joint = (
            None
            if i == 0
            else {
                "type": "hinge_y" if scen == "2d" else draw(st.sampled_from(["hinge_y", "hinge_z"])),
                "limit": 45.0,
                "gear": 60,
            }
        )
        free = [k for k in range(i) if children[k] < 3]
        parent = -1 if i == 0 else draw(st.sampled_from(free))
        if parent >= 0:
            children[parent] += 1
        children.append(0)
        nodes.append(
            {
                "parent": parent,
                "extent": [round(v, 9) for v in ext],
                "radius": draw(st.floats(0.04, 0.07)),
                "attachment": 0.0 if i == 0 else draw(st.sampled_from([0.0, 0.5, 1.0, draw(st.floats(0, 1))])),
                "joint": joint,
            }
        )
    return {"scenario": scen, "nodes": nodes}


@pytest.mark.slow
def test_crossing_limbs_are_accepted():
    """Touching or crossing centre lines are accepted (SPEC 2: the release does; the Decision that
    refused them is withdrawn); the release's limb rule is placement-time only (mutation moves
    subtrees unchecked), so parse_body does not require it either. random_geometry draws trees
    inside every range of their scenario, so parse_body must accept every one of them, and many
    of them touch."""
    seen = {"accepted": 0, "touching": 0}

    @settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)
    @given(data=random_geometry())
    def check(data):
        body = parse_body(data)  # a refusal (MorphologyError) fails the test with its example
        seen["accepted"] += 1
        if first_crossing(body) is not None:
            seen["touching"] += 1
            event("accepted, touching")

    check()
    # every drawn tree accepted, and enough of them touching (518 of 600 here) that a parse_body
    # refusing touching limbs fails
    assert seen["accepted"] >= 500 and seen["touching"] >= seen["accepted"] // 4, seen


def test_a_limb_on_top_of_another_is_accepted(tmp_path):
    """A body file is checked for structure and ranges, not for where its limbs lie (docs/
    reliability.md); `python -m tame_warp.check placement=true` applies the release's rule."""
    from tame_warp import check

    data = __import__("bodies").walker().to_dict()
    data["nodes"].append(copy.deepcopy(data["nodes"][3]))  # a second foot exactly on top of node 3
    body = parse_body(data)
    assert first_crossing(body).startswith("node 3: its centre line touches node 4's")
    path = tmp_path / "twofeet.json"
    path.write_text(json.dumps(data))

    def run(*words):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = check.main(list(words))
        return code, out.getvalue().splitlines(), err.getvalue().splitlines()

    code, lines, _ = run(str(path))
    assert code == 0 and "placement: not checked" in lines[3] and "touching centre lines (accepted): node 3" in lines[4]
    code, lines, _ = run(str(path), "placement=true")
    # the foot lies on node 4's centre line from its start: no trim lets the release accept it
    assert code == 1 and lines[3].startswith("placement: fails: node 3: limb comes within 0.0000 of node 4's")
    walker = tmp_path / "walker.json"
    walker.write_text(json.dumps(__import__("bodies").walker().to_dict()))
    assert run(f"body={walker}", "placement=true")[:2] == (
        0,
        [
            "walker: a 2d body, 4 nodes, 3 joints",
            "structure: ok (the JSON contract: fields, types, parents before children, finite numbers)",
            "ranges: ok (scenario 2d: extents, radii, attachments, joint types, limits, gears)",
            "placement: ok (the release's rule, order-free)",
            "touching centre lines: none",
        ],
    )
    data["nodes"][2]["radius"] = 0.5
    path.write_text(json.dumps(data))
    code, lines, err = run(str(path), "placement=true")
    assert code == 2 and not lines and len(err) == 1 and err[0].startswith("error: node 2.radius: 0.5 is out of range")


def test_load_json_of_a_bad_file_is_one_line(tmp_path):
    for text in ("{", "[1, 2", "\xff\xfe", '{"scenario": "2d", "nodes": [' + "1" * 5000 + "]}"):
        p = tmp_path / "b.json"
        p.write_bytes(text.encode("latin-1"))
        with pytest.raises(MorphologyError, match="^body: ") as exc:
            load_json(p)
        assert "\n" not in str(exc.value)
    with pytest.raises(MorphologyError, match="^body: cannot read"):
        load_json(tmp_path / "missing.json")


# ---- the evolve command line, end to end through main() ---------------------------------------
RUN_KEYS = [f.name for f in dataclasses.fields(RunConfig)]
SC_KEYS = [
    "rollout.steps",
    "rollout.primitive",
    "physics.timestep",
    "morphology.max_nodes",
    "morphology.gear",
    "morphology.radius",
    "terrain.max_height",
    "fitness.lam",
    "mutation.bogus",
    "nonsense.key",
]
word_value = st.one_of(
    VALUES,
    st.sampled_from(
        [
            "",
            "[]",
            "[1,[2]]",
            "{a:1}",
            "'quoted'",
            '"x y"',
            "a,b",
            "1,2,3",
            "${oc.env:HOME}",
            "-1",
            "1e400",
            "-0.0",
            "0x1f",
            "üñí",
            "a=b",
            "tame",
            "cpu",
            "cuda:0",
            "native",
        ]
    ),
)
word = st.one_of(
    st.builds(
        lambda k, v: f"{k}={v}", st.sampled_from(RUN_KEYS + SC_KEYS + ["", "+seed", "~seed", "a b", "--x"]), word_value
    ),
    st.text(alphabet="abcz=,.-+~[]{}'\" 019", max_size=12),
)


@settings(max_examples=800, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(words=st.lists(word, min_size=1, max_size=4), multirun=st.booleans())
def test_cli_words_fail_with_one_line_exit_2(words, multirun, tmp_path_factory):
    """Whatever the words, main() either hands a valid config to run() or prints exactly one line
    `error: <key>: ...` naming a key or word it was given and returns 2; never a traceback."""
    calls = []
    argv = (["-m"] if multirun else []) + words
    err = io.StringIO()
    with (
        mock.patch.object(evolve.command, "run", lambda cfg, sc, ov, given=None: calls.append(cfg)),
        contextlib.redirect_stderr(err),
        contextlib.redirect_stdout(io.StringIO()),
    ):
        code = evolve.main(argv)
    if code == 0:
        assert calls or any(w in ("-h", "--help") for w in words)
        event("accepted")
        return
    event("refused")
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and not calls and len(lines) == 1, (code, lines)
    assert lines[0].startswith("error: ")
    field_ = lines[0][len("error: ") :].split(":", 1)[0]
    assert any(field_ == w.split("=", 1)[0].lstrip("+~") or field_ in w for w in words) or field_ in RUN_KEYS, lines
