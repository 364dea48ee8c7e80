"""Bodies in the authors' release's format: its pickled ``optimal_agents`` ``Morphology``.

The release's evaluator (``scripts/train_rl.py``) takes a body as ``morphology: <path>.pkl``,
read by its ``Morphology.load`` (a plain ``pickle.load``). `write_release_body` writes one of our
bodies so that loading it *runs the release's own constructors*: the pickle names the release's
``Node`` and ``Morphology`` classes by module (resolved with ``importlib.import_module`` when
it is loaded), so its node ids, segments, embeddings and MJCF come from its code, not ours, and
this module never imports the release. `read_release_body` reads such a pickle, or one the
release saved itself, back into our tree, without the release's classes.

The mapping (SPEC 2): a release node is (extent, radius, attachment_point, joint, joint_limit,
gear) with joint 0 = fixed, 2 = hinge about row y of the parent's basis, 3 = row z (our
``hinge_y`` / ``hinge_z``); its ranges (node_kwargs) and physics (geom/joint/global kwargs) are
the scenario's, in the release's key names. The release draws gears as ``int(U(lo, hi))``, so its
gear range is ours with the upper end one higher (2d: ours [50, 89], its (50, 90)).
"""

from __future__ import annotations

import importlib
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from ..scenarios import Scenario, load_scenario
from .tree import Joint, Morphology, MorphologyError, Node

RELEASE_NODE = ("optimal_agents.morphology.node", "Node")
RELEASE_MORPHOLOGY = ("optimal_agents.morphology.morphology", "Morphology")
JOINT_CODES = {"fixed": 0, "hinge_y": 2, "hinge_z": 3}
JOINT_TYPES_BY_CODE = {v: k for k, v in JOINT_CODES.items()}
RELEASE_FRICTION_TAIL = (0.1, 0.1)  # the release's torsional and rolling friction (unused at condim 3)


class _ModuleRef:
    """A module of the release, imported when the pickle is loaded."""

    def __init__(self, module: str):
        self.module = module

    def __call__(self, *args: Any, **kwargs: Any) -> Any:  # pickle's reduce wants a callable
        raise TypeError("a reference to a release module is only for pickling")

    def __reduce__(self):
        return importlib.import_module, (self.module,)


class _ClassRef:
    """A class of the release by module and name, looked up when the pickle is loaded."""

    def __init__(self, module: str, name: str):
        self.module = _ModuleRef(module)
        self.name = name

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("a reference to a release class is only for pickling")

    def __reduce__(self):
        return getattr, (self.module, self.name)


class _Call:
    """`cls(*args)` at load time, then ``__dict__.update(state)`` (pickle's BUILD) if given."""

    def __init__(self, cls: _ClassRef, args: tuple, state: dict | None = None):
        self.cls, self.args, self.state = cls, args, state

    def __reduce__(self):
        return (self.cls, self.args) if self.state is None else (self.cls, self.args, self.state)


def release_kwargs(sc: Scenario, body: Morphology | None = None) -> dict[str, Any]:
    """The release's Morphology keyword arguments for scenario `sc` (its predefined functions'
    values for 2d, 3d, the arms and the cheetah, derived from our scenario). With `body`, the
    node ranges are widened to hold it: the release asserts every node inside them, and a
    hand-designed body (the cheetah in 2d's physics) is outside an evolved scenario's. The
    ranges only scale the release's graph features and its mutation, which its MLP evaluation
    never uses."""
    m, p = sc.morphology, sc.physics
    global_kwargs: dict[str, Any] = {"option.timestep": float(p.timestep)}
    if p.integrator == "rk4":
        global_kwargs["option.integrator"] = "RK4"
    if p.total_mass is not None:
        global_kwargs["compiler.settotalmass"] = float(p.total_mass)
    joint_kwargs: dict[str, Any] = {"damping": float(p.damping), "armature": float(p.armature)}
    if p.stiffness:
        joint_kwargs["stiffness"] = float(p.stiffness)
    node_kwargs: dict[str, Any] = {
        "extent_range": float(max(m.extent_max)),
        "radius_range": [float(m.radius[0]), float(m.radius[1])],
        "joint_range": (float(m.limit[0]), float(m.limit[1])),
        "gear_range": (float(m.gear[0]), float(m.gear[1]) + 1.0),
    }
    if m.chain and m.fixed_attachment is not None:
        node_kwargs["only_end"] = True
    if body is not None:
        joints = [n.joint for n in body.nodes if n.joint is not None and n.joint.actuated]
        node_kwargs["extent_range"] = max(
            node_kwargs["extent_range"], *(float(abs(v)) for n in body.nodes for v in n.extent)
        )
        radii = [float(n.radius) for n in body.nodes]
        node_kwargs["radius_range"] = [
            min(node_kwargs["radius_range"][0], *radii),
            max(node_kwargs["radius_range"][1], *radii),
        ]
        if joints:
            lo, hi = node_kwargs["joint_range"]
            node_kwargs["joint_range"] = (min(lo, *(j.limit for j in joints)), max(hi, *(j.limit for j in joints)))
            lo, hi = node_kwargs["gear_range"]
            node_kwargs["gear_range"] = (min(lo, *(j.gear for j in joints)), max(hi, *(j.gear for j in joints)))
    return {
        "two_dim": m.root == "planar",
        "one_dim": m.root == "fixed_base",
        "geom_kwargs": {
            "contype": 1,
            "conaffinity": 1,
            "condim": int(p.condim),
            "friction": [float(p.friction), *RELEASE_FRICTION_TAIL],
        },
        "joint_kwargs": joint_kwargs,
        "global_kwargs": global_kwargs,
        "node_kwargs": node_kwargs,
    }


def _release_node(body: Morphology, i: int, node_kwargs: dict[str, Any]) -> _Call:
    n = body.nodes[i]
    if n.joint is None:  # the root: the release zeroes its joint
        code, limit, gear = 0, 0.0, 0.0
    else:
        if n.joint.type not in JOINT_CODES:
            raise MorphologyError(f"node {i}.joint.type: {n.joint.type!r} has no release code")
        code, limit, gear = JOINT_CODES[n.joint.type], float(n.joint.limit), float(n.joint.gear)
    args = (
        [float(v) for v in n.extent],
        float(n.radius),
        float(n.attachment),
        code,
        limit,
        gear,
        node_kwargs["extent_range"],
        list(node_kwargs["radius_range"]),
        tuple(node_kwargs["joint_range"]),
        tuple(node_kwargs["gear_range"]),
        bool(node_kwargs.get("only_end", False)),
    )
    children = [_release_node(body, c, node_kwargs) for c in body.children(i)]
    return _Call(_ClassRef(*RELEASE_NODE), args, {"_children": children})


def release_body_bytes(body: Morphology, scenario: Scenario | None = None) -> bytes:
    """`body` as the bytes of the release's pickled Morphology (see the module docstring), with
    the physics of `scenario` (default: the body's own)."""
    sc = scenario or load_scenario(body.scenario)
    kw = release_kwargs(sc, body)
    root = _release_node(body, 0, kw["node_kwargs"])
    morph = _Call(
        _ClassRef(*RELEASE_MORPHOLOGY),
        (
            root,
            kw["two_dim"],
            kw["one_dim"],
            kw["geom_kwargs"],
            kw["joint_kwargs"],
            kw["global_kwargs"],
            kw["node_kwargs"],
        ),
    )
    return pickle.dumps(morph, protocol=4)


def write_release_body(body: Morphology, path: str | Path, scenario: Scenario | None = None) -> Path:
    """Write `body` where the release's evaluator reads it (``morphology: <path>``); the release
    appends ``.pkl`` to a path without it, so the written path always ends in ``.pkl``."""
    path = Path(path)
    if path.suffix != ".pkl":
        path = path.with_name(path.name + ".pkl")
    path.write_bytes(release_body_bytes(body, scenario))
    return path


class _Stored:
    """A release object as its pickle holds it: the constructor's arguments (a body that
    `write_release_body` wrote) or the instance dict (one the release saved), nothing run."""

    def __init__(self, *args: Any):
        self.args = args

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


class _StoredModule:
    """A release module at read time: its classes are `_Stored` stand-ins."""

    def __init__(self, name: str):
        self.name = name

    def __getattr__(self, name: str) -> type:
        return type(name, (_Stored,), {})


def _release_module(name: str) -> _StoredModule:
    if not name.startswith("optimal_agents."):
        raise pickle.UnpicklingError(f"body: the pickle imports {name!r}, not a module of the release")
    return _StoredModule(name)


# What a release body's pickle may name besides the release's classes: the stock reconstruction
# helpers and numpy's arrays (the release stores its embeddings). Anything else is refused, so
# reading a body file cannot run other code.
_SAFE_GLOBALS = {("builtins", "getattr"), ("copyreg", "_reconstructor"), ("builtins", "object")}
_NUMPY_NAMES = ("_reconstruct", "ndarray", "dtype", "scalar", "_frombuffer")


class _ReleaseUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if module.startswith("optimal_agents."):
            return getattr(_StoredModule(module), name)
        if (module, name) == ("importlib", "import_module"):
            return _release_module
        if (module, name) in _SAFE_GLOBALS or (module.split(".")[0] == "numpy" and name in _NUMPY_NAMES):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"body: the pickle names {module}.{name}, which a release body never does")


def _node_fields(obj: Any) -> tuple[list[float], float, float, int, float, float, list[Any]]:
    args = obj.__dict__.get("args")
    if isinstance(args, tuple) and len(args) >= 6:
        extent, radius, attachment, code, limit, gear = args[:6]
    else:
        d = obj.__dict__
        extent, radius, attachment = d["extent"], d["radius"], d["_attachment_point"]
        code, limit, gear = d["_joint"], d["joint_limit"], d["gear"]
    return list(extent), float(radius), float(attachment), int(code), float(limit), float(gear), obj._children


def from_release_bytes(data: bytes, scenario: str) -> Morphology:
    """A release-format body (one `write_release_body` wrote, or one the release saved) as our
    tree, in the release's node order (depth first, children in order)."""
    try:
        obj = _ReleaseUnpickler(io.BytesIO(data)).load()
    except (pickle.UnpicklingError, EOFError, AttributeError, KeyError, TypeError, ValueError) as exc:
        raise MorphologyError(f"body: not a release body pickle ({exc})") from None
    args = obj.__dict__.get("args")
    root = args[0] if isinstance(args, tuple) and args else obj.__dict__.get("root")
    if root is None:
        raise MorphologyError("body: the pickle holds no release Morphology (no root node)")
    nodes: list[Node] = []

    def walk(o: Any, parent: int) -> None:
        extent, radius, attachment, code, limit, gear, children = _node_fields(o)
        i = len(nodes)
        joint = None
        if parent >= 0:
            if code not in JOINT_TYPES_BY_CODE:
                raise MorphologyError(f"node {i}.joint: release joint code {code} is not one of 0, 2, 3")
            joint = Joint(JOINT_TYPES_BY_CODE[code], limit, gear)
        # a root has no parent to attach to: the release keeps its default 1 there, unused
        nodes.append(
            Node(parent, np.array(extent, dtype=np.float64), radius, attachment if parent >= 0 else 0.0, joint)
        )
        for c in children:
            walk(c, i)

    walk(root, -1)
    return Morphology(scenario, nodes)


def read_release_body(path: str | Path, scenario: str) -> Morphology:
    """`from_release_bytes` of a file."""
    return from_release_bytes(Path(path).read_bytes(), scenario)


__all__ = [
    "JOINT_CODES",
    "from_release_bytes",
    "read_release_body",
    "release_body_bytes",
    "release_kwargs",
    "write_release_body",
]
