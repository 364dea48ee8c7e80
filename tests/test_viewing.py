"""Seeing the bodies: renderer, videos, galleries, the run report, the Newton/Viser viewer, the notebook."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bodies import walker

from tame_warp import morphology as M
from tame_warp import render, report, viewer
from tame_warp.experiment import environment
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario
from tame_warp.trajectory import frames_per_episode, record

ROOT = Path(__file__).resolve().parents[1]
IN_CI = bool(os.environ.get("CI"))


def _limb_pixels(img: np.ndarray) -> int:
    """Pixels of strongly saturated colour: the limbs (floor, sky, terrain and UI are near grey)."""
    a = img.astype(int)
    return int(((a.max(2) - a.min(2)) > 70).sum())


@pytest.fixture(scope="module")
def sc():
    return load_scenario("2d", ["rollout.steps=40"])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, sc):
    """A small run directory by hand: three bodies, two generations (as evolve writes them)."""
    d = tmp_path_factory.mktemp("run")
    rng = np.random.default_rng(0)
    bodies = [walker(), M.mutate(walker(), sc, rng), M.mutate(walker(), sc, rng)]
    fits = [0.31, 0.52, None]
    with open(d / "bodies.jsonl", "w") as f:
        for i, (b, fit) in enumerate(zip(bodies, fits)):
            f.write(
                json.dumps(
                    {
                        "id": i,
                        "parent_id": None if i == 0 else 0,
                        "generation": min(i, 1),
                        "fitness": fit,
                        "fitness_history": [[0, 0.1 * (i + 1)], [1, fit]],
                        "valid_episodes": 8,
                        "morphology": b.to_dict(),
                    }
                )
                + "\n"
            )
    with open(d / "generations.jsonl", "w") as f:
        for g in range(2):
            f.write(
                json.dumps(
                    {
                        "generation": g,
                        "best_fitness": 0.3 + 0.2 * g,
                        "mean_fitness": 0.2,
                        "top5_mean_fitness": 0.25,
                        "best_id": 1,
                        "n_bodies": 2 + g,
                        "children": 1,
                        "seconds": 3.0,
                        "sim_seconds": 1.0,
                        "train_seconds": 1.5,
                        "classifier_accuracy": 0.3 + 0.1 * g,
                        "classifier_loss": 1.3,
                        "invalid_episodes": 0,
                        "mean_joints": 3.0,
                    }
                )
                + "\n"
            )
    (d / "config.json").write_text(
        json.dumps(
            {
                "run": {"scenario": "2d", "algo": "tame", "seed": 0},
                "scenario": {"name": "2d"},
                "scenario_overrides": ["rollout.steps=40"],
                "experiment": environment(),
            }
        )
    )
    return d


# ---- renderer -----------------------------------------------------------------------------------
def test_body_image_has_the_size_and_shows_the_body(sc):
    img = render.body_image(walker(), sc, 320, 240)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    assert img.std() > 10  # not blank
    assert _limb_pixels(img) > 500  # the coloured limbs are there
    assert render.gl_backend() in render.GL_BACKENDS


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_gl_backend_by_environment(backend):
    """MUJOCO_GL picks the context; the image is the same size and not blank with either."""
    import ctypes.util

    lib = {"egl": "EGL", "osmesa": "OSMesa"}[backend]
    if ctypes.util.find_library(lib) is None:
        if IN_CI:
            pytest.fail(f"lib{lib} is missing: the README's install command installs it (libegl-mesa0, libosmesa6)")
        pytest.skip(f"lib{lib} is not installed")
    code = (
        "from tame_warp import render; from tame_warp.scenarios import load_scenario; import sys; "
        "sys.path.insert(0, 'tests'); from bodies import walker; "
        "img = render.body_image(walker(), load_scenario('2d'), 160, 120); "
        "print(render.gl_backend(), img.shape, float(img.std()))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": backend},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    name, rest = out.stdout.split(" ", 1)
    assert name == backend and "(120, 160, 3)" in rest and float(rest.rsplit(" ", 1)[1]) > 10


def test_falls_back_to_osmesa_when_egl_fails():
    import ctypes.util

    if ctypes.util.find_library("OSMesa") is None:
        if IN_CI:
            pytest.fail("libOSMesa is missing: the README's install command installs libosmesa6")
        pytest.skip("libOSMesa is not installed")
    code = (
        "import tame_warp.render as r; real = r._import_context\n"
        "def no_egl(name):\n"
        "    if name == 'egl': raise ImportError('no EGL here')\n"
        "    return real(name)\n"
        "r._import_context = no_egl; print(r.gl_backend())"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "osmesa", out.stderr[-2000:]


def test_video_has_one_frame_per_recorded_step(tmp_path, sc):
    import imageio.v3 as iio

    path = tmp_path / "v.mp4"
    n = render.body_video(walker(), sc, path, episodes=2, seed=3, width=160, height=120, every=4)
    assert n == 2 * frames_per_episode(40, 4) == 22
    frames = iio.imread(path)
    assert frames.shape == (22, 120, 160, 3)
    assert frames.std() > 10


def test_recording_ends_where_the_native_rollout_ends(sc):
    """trajectory.record steps with the native backend's controls: same labels, same final state."""
    body = walker()
    rng = np.random.default_rng(1)
    labels = [rng.integers(0, 4, size=(3, body.num_joints))]
    r = collect([body], sc, 3, np.random.default_rng(2), backend="native", labels=labels, reset_noise=False, flat=True)
    rec = record([body], sc, 3, np.random.default_rng(2), labels=labels, reset_noise=False, flat=True, every=5)
    assert rec.qpos.shape == (3, frames_per_episode(40, 5), rec.pm.model.nq)
    np.testing.assert_array_equal(rec.body_labels(0), labels[0])
    for e in range(3):
        d = rec.poses(e, rec.frames - 1)
        final = d.xpos[rec.pm.limb_body[0, : body.num_nodes]] - rec.pm.slot_origin[0]  # s_T = xpos (SPEC 3)
        np.testing.assert_allclose(final, r.states[0][e], atol=1e-9)  # both unpadded, the same steps


def test_gallery_of_a_run(tmp_path, run_dir):
    out = tmp_path / "g.png"
    assert render.main([f"body={run_dir}", f"out={out}", "top=2", "cols=2", "width=320", "height=240"]) == 0
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (120 + 34, 2 * 160, 3)  # 2 tiles of width/2 x height/2 under a title line
    assert _limb_pixels(img) > 200
    src = render.load_source(str(run_dir))
    assert [e.id for e in src.entries] == [1, 0, 2]  # best first, no fitness last


def test_image_of_a_body_json(tmp_path):
    M.save_json(walker(), tmp_path / "w.json")
    assert render.main([f"body={tmp_path / 'w.json'}", "width=200", "height=150"]) == 0
    from PIL import Image

    assert Image.open(tmp_path / "w.png").size == (200, 150)


@pytest.mark.slow
def test_predefined_bodies_by_name(tmp_path):
    """body=cheetah / body=reacher mean what they mean to evaluate (runs.load_source)."""
    from PIL import Image

    for name, scenario in (("cheetah", "cheetah"), ("reacher", "reach")):
        src = render.load_source(name)
        assert src.scenario.name == scenario and not src.is_run and len(src.entries) == 1
        out = tmp_path / f"{name}.png"
        assert render.main([f"body={name}", f"out={out}", "width=200", "height=150"]) == 0
        img = np.asarray(Image.open(out).convert("RGB"))
        assert img.shape[1] == 200 and _limb_pixels(img) > 100
    usd = tmp_path / "c.usda"
    assert viewer.main(["body=cheetah", "episodes=1", "every=50", f"usd={usd}"]) == 0
    assert usd.stat().st_size > 1000


# ---- report -----------------------------------------------------------------------------------
def test_report_writes_plots_and_a_self_contained_page(tmp_path, run_dir):
    assert report.main([str(run_dir), f"out={tmp_path / 'rep'}", "top=3"]) == 0
    page = (tmp_path / "rep" / "index.html").read_text()
    for name in ("fitness", "accuracy", "sizes", "time", "gallery"):
        assert (tmp_path / "rep" / f"{name}.png").stat().st_size > 1000
    assert page.count("data:image/png;base64,") == 5  # every image inside the page: no server, no side files
    assert "<td>0.5200</td>" in page and "best fitness" in page


# ---- bad input ----------------------------------------------------------------------------------
BAD = [
    (render, [], "body: missing"),
    (render, ["body=/no/such/file.json"], "body: no such file or directory"),
    (render, ["body=RUN", "out=x.gif"], "out: 'x.gif' must end in one of .png, .mp4"),
    (render, ["body=RUN", "width=321"], "width: 321 must be even"),
    (render, ["body=RUN", "episodes=0"], "episodes: 0 is out of range [1, 100]"),
    (render, ["body=RUN", "colour=red"], "colour: unknown key; allowed: body, out,"),
    (render, ["body=RUN", "top=1,2"], "top: several values given"),
    (render, ["body=RUN", "terrain=maybe"], "terrain: expected true or false"),
    (report, [], "run: missing"),
    (report, ["/no/such/run"], "run: no such file or directory"),
    (report, ["RUN", "top=0"], "top: 0 is out of range [1, 30]"),
    (report, ["cheetah"], "run: cheetah is not a run directory"),
    (viewer, ["play=/no/such.viser"], "play: no such file"),
    (viewer, ["body=RUN", "viser=out.txt"], "viser: 'out.txt' must end in one of .viser"),
    (viewer, ["body=RUN", "port=80"], "port: 80 is out of range [1024, 65535]"),
]


@pytest.mark.parametrize("mod,words,msg", BAD, ids=[f"{m.__name__.rsplit('.', 1)[1]}:{' '.join(w)}" for m, w, _ in BAD])
def test_bad_input_one_line_exit_2(mod, words, msg, run_dir, capsys):
    words = [w.replace("RUN", str(run_dir)) for w in words]
    assert mod.main(words) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and msg in err, err


def test_bad_input_from_the_shell():
    out = subprocess.run(
        [sys.executable, "-m", "tame_warp.render", "body=/no/such.json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and out.stderr == "error: body: no such file or directory: /no/such.json\n"


# ---- Newton viewer ------------------------------------------------------------------------------
def _browser():
    sys.path.insert(0, str(Path(__file__).parent))
    import browser

    if browser.chromium() is None:
        if IN_CI:
            pytest.fail("chromium is missing: the README's install command installs it (apt-get install chromium)")
        pytest.skip("chromium is not installed")
    return browser


def _scene_pixels(png: Path, bottom: int = 0) -> int:
    """Saturated pixels of a Viser page below its notification and left of its control panel."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"))
    h, w, _ = img.shape
    return _limb_pixels(img[200 : h - bottom, 80 : w - 340])  # not the axes gizmo at the bottom left


def test_viser_live_page_shows_the_bodies(tmp_path, sc):
    browser = _browser()
    rng = np.random.default_rng(0)
    bodies = [walker(), M.mutate(walker(), sc, rng), M.mutate(walker(), sc, rng)]
    rec = record(bodies, sc, 1, rng, every=10)
    scene = viewer.newton_scene(rec)
    v = viewer.viser_viewer(scene)
    try:
        assert v.url.startswith("http://127.0.0.1:")  # never every interface
        assert viewer.replay(v, scene) == rec.frames
        browser.screenshot(v.url, str(tmp_path / "live.png"))
    finally:
        v.close()
    assert _scene_pixels(tmp_path / "live.png") > 500


def test_viser_replay_file_and_usd_export(tmp_path, run_dir):
    browser = _browser()
    rv, usd = tmp_path / "r.viser", tmp_path / "r.usda"
    assert viewer.main([f"body={run_dir}", "top=3", "episodes=1", "every=10", f"viser={rv}", f"usd={usd}"]) == 0
    assert rv.stat().st_size > 1000
    from pxr import Usd

    stage = Usd.Stage.Open(str(usd))
    assert stage.GetEndTimeCode() >= frames_per_episode(40, 10) - 1
    server, url = viewer.play_server(rv)
    try:
        assert url.startswith("http://127.0.0.1:")
        browser.screenshot(url, str(tmp_path / "play.png"))
    finally:
        server.shutdown()
    assert _scene_pixels(tmp_path / "play.png", bottom=60) > 500


# ---- notebook -----------------------------------------------------------------------------------
def _outputs(nb) -> tuple[str, int]:
    outs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    return "".join(o.get("text", "") for o in outs), sum("image/png" in o.get("data", {}) for o in outs)


def test_the_committed_notebook_carries_its_outputs():
    """It reads without being run (python notebooks/regenerate.py writes them)."""
    import nbformat

    text, images = _outputs(nbformat.read(ROOT / "notebooks" / "batched_rollouts.ipynb", as_version=4))
    assert "rank 1: body" in text and "OpenGL backend:" in text and images == 3


@pytest.mark.slow
def test_notebook_runs_top_to_bottom():
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "notebooks" / "batched_rollouts.ipynb", as_version=4)
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "notebooks")}}
    ).execute()
    out, images = _outputs(nb)
    assert "rank 1: body" in out and "OpenGL backend:" in out
    assert images == 3  # final states, confusion matrix, best and worst body
