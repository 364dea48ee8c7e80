"""A population model built from the kept box-column template is the model built from scratch.

`scene.build_population` starts a population on the release's columns from a copy of a spec that
holds the plane and every slot's columns (`scene.ColumnTemplate`), with this population's heights
set; `reuse_terrain=False` adds every column anew. Every array of the two MjModels must be equal,
generation after generation (new bodies, new terrains, an empty slot)."""

import mujoco
import numpy as np
import pytest

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.scenarios import load_scenario


def arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {n: getattr(m, n) for n in dir(m) if not n.startswith("_") and isinstance(getattr(m, n), np.ndarray)}


@pytest.mark.parametrize("name", ["2d", "3d"])
def test_template_built_population_equals_one_built_from_scratch(name):
    sc = load_scenario(name)
    rng = np.random.default_rng(11)
    for generation in range(3):
        bodies = [M.sample(sc, rng) for _ in range(2 if generation < 2 else 1)]
        terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
        kept = scene.build_population(bodies, sc, slots=2, terrains=terrains)
        fresh = scene.build_population(bodies, sc, slots=2, terrains=terrains, reuse_terrain=False)
        a, b = arrays(kept.model), arrays(fresh.model)
        assert a.keys() == b.keys() and len(a) > 300
        assert [k for k in a if not np.array_equal(a[k], b[k])] == []
        assert kept.spec.to_xml() == fresh.spec.to_xml()
        # the columns are this generation's, not the template's first ones
        cols = [i for i in range(kept.model.ngeom) if kept.model.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX]
        assert np.isclose(2 * kept.model.geom_size[cols[: sc.terrain.resolution[0]], 2].max(), terrains[0][0].max())


def test_template_refuses_a_missing_height_map():
    sc = load_scenario("2d")
    with pytest.raises(ValueError, match="terrains"):
        scene.column_spec(sc, [np.zeros((1, 60)), None])


def test_a_3d_generation_is_one_model():
    """No geom budget (issue 32): 24 bodies of 3d on the columns fit one model, under the NXN
    broadphase's pair limit, and so does the worst case of full-size bodies."""
    sc = load_scenario("3d")
    assert scene.slots_per_model(sc, 24) == 24
    worst = scene.pairs_per_slot(sc)
    n, cols = sc.morphology.max_nodes, 30 * 30
    assert worst == n * (n - 1) // 2 + n * (cols + 1)  # limbs with each other, with columns and plane
    assert 24 * worst < scene.NXN_PAIR_LIMIT
    assert scene.slots_per_model(load_scenario("2d"), 48) == scene.MAX_SLOTS
