"""Pictures of bodies with MuJoCo's offscreen renderer: a body at rest, a video of it executing
random primitives, and a gallery of a run's top-k bodies with their fitness written on them.

    python -m tame_warp.render body=runs/2d-tame-s0/best.json                  # -> best.png beside it
    python -m tame_warp.render body=runs/2d-tame-s0/best.json out=best.mp4 episodes=3
    python -m tame_warp.render body=runs/2d-tame-s0 out=gallery.png top=6      # a run: the gallery
    python -m tame_warp.render body=runs/2d-tame-s0 out=best.mp4               # a run: its best body

OpenGL: MUJOCO_GL=egl or osmesa picks the context; unset, EGL is tried (GPU machines, and Mesa's
software EGL on CPU machines), then OSMesa. Renderers are closed explicitly (OSMesa's finaliser
errors at interpreter exit otherwise). Videos are H.264 MP4 through imageio-ffmpeg.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .cli import main_guard
from .morphology import Morphology
from .runs import BodyEntry, RunDir, load_source
from .scenarios import ConfigError, Scenario
from .scene import PopulationModel, body_model
from .schema import key, parse_words, specs
from .trajectory import Recording, frames_per_episode, record

GL_BACKENDS = ("egl", "osmesa")
LIMB_COLOURS = np.array(  # root first, then the limbs in node order (cycled)
    [
        [0.85, 0.37, 0.01],
        [0.12, 0.47, 0.71],
        [0.17, 0.63, 0.17],
        [0.84, 0.15, 0.16],
        [0.58, 0.40, 0.74],
        [0.55, 0.34, 0.29],
        [0.89, 0.47, 0.76],
        [0.09, 0.75, 0.81],
        [0.74, 0.74, 0.13],
        [0.50, 0.50, 0.50],
    ]
)


class RenderError(RuntimeError):
    """No offscreen OpenGL context could be made."""


# ---- OpenGL context --------------------------------------------------------------------------
_GL: dict[str, object] = {}


def _import_context(name: str):
    if "OpenGL" not in sys.modules:
        # PyOpenGL binds its platform at first import; a PYOPENGL_PLATFORM inherited from a parent
        # process that rendered with the other backend would make this import fail
        os.environ["PYOPENGL_PLATFORM"] = name
    if name == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    return GLContext


def gl_backend() -> str:
    """The offscreen backend in use: MUJOCO_GL if it is egl or osmesa, else the first that works."""
    _context_class()
    return str(_GL["name"])


def _context_class():
    if "cls" in _GL:
        return _GL["cls"]
    want = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = [want] if want in GL_BACKENDS else list(GL_BACKENDS)
    errors = []
    for name in order:
        try:
            cls = _import_context(name)
            ctx = cls(16, 16)  # a context can be made, not only imported
            ctx.free()
        except Exception as exc:  # ImportError, EGL/OSMesa errors: try the next one
            errors.append(f"{name}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            continue
        # a subclass without __del__: the context is freed by Offscreen.close, never at exit
        _GL["cls"] = type(f"_Owned{cls.__name__}", (cls,), {"__del__": lambda self: None})
        _GL["name"] = name
        return _GL["cls"]
    raise RenderError(
        "no offscreen OpenGL context (" + "; ".join(errors) + "); install Mesa's EGL "
        "(Debian: libegl-mesa0) or OSMesa (libosmesa6), or set MUJOCO_GL"
    )


class Offscreen:
    """One OpenGL context and MuJoCo render context for a model; close() frees both."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        self.model, self.width, self.height = model, int(width), int(height)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        self._gl = _context_class()(self.width, self.height)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self.scene = mujoco.MjvScene(model, maxgeom=10000)
        self.option = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._buf = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> np.ndarray:
        """(height, width, 3) uint8 RGB, top row first."""
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model, data, self.option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene
        )
        mujoco.mjr_render(self._rect, self.scene, self._ctx)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._ctx)
        return np.flipud(self._buf).copy()

    def close(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> Offscreen:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---- the scene's looks ---------------------------------------------------------------------------
def decorate(pm: PopulationModel, width: int = 640, height: int = 480) -> mujoco.MjModel:
    """A render model of `pm`: colours, a checker floor, a sky, a light. Visual only: the model's
    qpos layout is unchanged, so `pm`'s (and a Recording's) states render as they are."""
    spec = pm.spec
    spec.visual.global_.offwidth = max(640, int(width))
    spec.visual.global_.offheight = max(480, int(height))
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    names = {t.name for t in spec.textures}
    if "tw_sky" not in names:
        spec.add_texture(
            name="tw_sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.75, 0.85, 0.95],
            rgb2=[0.35, 0.45, 0.6],
            width=256,
            height=1536,
        )
        spec.add_texture(
            name="tw_grid",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.82, 0.82, 0.80],
            rgb2=[0.68, 0.68, 0.66],
            width=256,
            height=256,
        )
        mat = spec.add_material(name="tw_grid", texrepeat=[2, 2], texuniform=True, reflectance=0.0)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB.value] = "tw_grid"
        spec.worldbody.add_light(
            name="tw_sun",
            pos=[0, 0, 8],
            dir=[0.3, 0.3, -1],
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            diffuse=[0.6, 0.6, 0.6],
            specular=[0.1, 0.1, 0.1],
            castshadow=False,
        )
    for g in spec.geoms:
        name = g.name or ""
        if name == "ground":
            g.material = "tw_grid"
        elif name.endswith("_ground") or "_col" in name:
            g.rgba = [0.80, 0.72, 0.55, 1.0]  # terrain: a height field, or the release's box columns
        elif "_boxg" in name:
            g.rgba = [0.25, 0.45, 0.85, 1.0]
        elif name.startswith("s") and "_g" in name:
            k = int(name.rsplit("_g", 1)[1])
            g.rgba = [*LIMB_COLOURS[k % len(LIMB_COLOURS)], 1.0]
    return spec.compile()


def camera_for(
    pm: PopulationModel, slot: int, data: mujoco.MjData | None = None, margin: float = 1.3
) -> mujoco.MjvCamera:
    """A free camera framing the body in `slot`: a side view for planar bodies, from above for
    arms, an oblique view in 3d; looking at the body's limbs' centre (at rest if data is None)."""
    sc = pm.scenario
    body = pm.body(slot)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE.value
    pts = np.concatenate([body.starts(), body.ends()])
    centre = pts.mean(0)
    radius = float(np.max(np.linalg.norm(pts - centre, axis=1))) + max(n.radius for n in body.nodes)
    fovy = math.radians(float(pm.model.vis.global_.fovy))
    if sc.morphology.root == "fixed_base":
        reach = sum(float(np.linalg.norm(n.extent)) for n in body.nodes)
        half = max(0.55 * reach, 0.9) if sc.rollout.state == "boxes" else 0.55 * reach  # boxes at x 0.9, y +-0.65
        cam.lookat[:] = pm.slot_origin[slot] + np.array(
            [0.5 * max(reach, 1.0) if sc.rollout.state == "boxes" else 0.5 * reach, 0.0, 0.0]
        )
        cam.distance = margin * half / math.sin(fovy / 2)
        cam.azimuth, cam.elevation = 90.0, -65.0
        return cam
    if data is not None:
        ids = pm.limb_body[slot][pm.node_active[slot]]
        look = data.xipos[ids].mean(0)
    else:
        look = pm.slot_origin[slot] + centre + np.array([0.0, 0.0, float(pm.model.body_pos[pm.limb_body[slot, 0], 2])])
    cam.lookat[:] = look
    cam.distance = margin * radius / math.sin(fovy / 2)
    if sc.morphology.root == "planar":
        cam.azimuth, cam.elevation = 90.0, -12.0
    else:
        cam.azimuth, cam.elevation = 135.0, -25.0
    return cam


# ---- text on images ----------------------------------------------------------------------------
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: bitmap font, one size
        return ImageFont.load_default()


def caption(img: np.ndarray, lines: Sequence[str], size: int = 16) -> np.ndarray:
    """Write `lines` in the top-left corner on a translucent band."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img).convert("RGBA")
    band = Image.new("RGBA", im.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(band)
    font = _font(size)
    h = int(size * 1.35)
    w = max((draw.textlength(t, font=font) for t in lines), default=0)
    draw.rectangle([0, 0, int(w) + 12, h * len(lines) + 8], fill=(255, 255, 255, 190))
    for i, t in enumerate(lines):
        draw.text((6, 4 + i * h), t, fill=(20, 20, 20, 255), font=font)
    return np.asarray(Image.alpha_composite(im, band).convert("RGB"))


# ---- images, videos, galleries ------------------------------------------------------------------
def body_image(
    body: Morphology, sc: Scenario, width: int = 640, height: int = 480, title: str | None = None
) -> np.ndarray:
    """(height, width, 3) uint8: the body at its start pose (rest geometry) on flat ground."""
    pm = body_model(body, sc)
    model = decorate(pm, width, height)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with Offscreen(model, width, height) as r:
        img = r.render(data, camera_for(pm, 0))
    return caption(img, [title]) if title else img


def render_recording(
    rec: Recording, slot: int = 0, width: int = 640, height: int = 480, follow: bool = True, captions: bool = True
):
    """Yield one (height, width, 3) frame per recorded frame of every episode, camera on `slot`."""
    pm = rec.pm
    model = decorate(pm, width, height)
    data = mujoco.MjData(model)
    r = Offscreen(model, width, height)
    try:
        for e in range(rec.episodes):
            labels = " ".join(str(int(v)) for v in rec.body_labels(slot)[e])
            look = None
            for f in range(rec.frames):
                data.qpos[:] = rec.qpos[e, f]
                mujoco.mj_forward(model, data)
                cam = camera_for(pm, slot, data if follow else None)
                if follow:  # smooth the tracking so contact jitter does not shake the view
                    look = cam.lookat.copy() if look is None else 0.85 * look + 0.15 * cam.lookat
                    cam.lookat[:] = look
                img = r.render(data, cam)
                if captions:
                    img = caption(
                        img,
                        [
                            f"episode {e + 1}/{rec.episodes}  t = {f * rec.frame_dt:.2f} s",
                            f"primitives per joint: {labels}",
                        ],
                    )
                yield img
    finally:
        r.close()


def body_video(
    body: Morphology,
    sc: Scenario,
    path: str | os.PathLike,
    episodes: int = 2,
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    every: int = 2,
    terrain: bool = True,
    fps: int | None = None,
) -> int:
    """Write an MP4 of `body` running `episodes` random-primitive episodes; returns the frame count
    (= episodes * (steps // every + 1)). fps default: real time (1 / (every * timestep))."""
    import imageio.v2 as imageio

    rng = np.random.default_rng(seed)
    rec = record([body], sc, episodes, rng, flat=not terrain, every=every, nthread=1)
    fps = fps or max(1, round(1.0 / rec.frame_dt))
    n = 0
    writer = imageio.get_writer(
        str(path),
        fps=fps,
        codec="libx264",
        quality=7,
        macro_block_size=1,
        ffmpeg_log_level="error",
        pixelformat="yuv420p",
    )
    try:
        for img in render_recording(rec, 0, width, height):
            writer.append_data(img)
            n += 1
    finally:
        writer.close()
    return n


def gallery(
    entries: Sequence[BodyEntry],
    sc: Scenario,
    cols: int = 3,
    tile: tuple[int, int] = (360, 270),
    title: str | None = None,
) -> np.ndarray:
    """A grid image of bodies at rest, each captioned with its rank, id, generation and fitness."""
    from PIL import Image, ImageDraw

    if not entries:
        raise ValueError("gallery: no bodies")
    cols = max(1, min(cols, len(entries)))
    rows = math.ceil(len(entries) / cols)
    w, h = tile
    top = 34 if title else 0
    sheet = Image.new("RGB", (cols * w, rows * h + top), (255, 255, 255))
    if title:
        ImageDraw.Draw(sheet).text((8, 7), title, fill=(20, 20, 20), font=_font(18))
    for i, e in enumerate(entries):
        fit = "none" if e.fitness is None else f"{e.fitness:.3f}"
        head = f"#{i + 1}  fitness {fit}"
        sub = ", ".join(
            p
            for p in (
                f"body {e.id}" if e.id is not None else "",
                f"gen {e.generation}" if e.generation is not None else "",
                f"{e.body.num_joints} joints",
            )
            if p
        )
        img = body_image(e.body, sc, w, h)
        img = caption(img, [head, sub], size=15)
        sheet.paste(Image.fromarray(img), ((i % cols) * w, top + (i // cols) * h))
    return np.asarray(sheet)


def save_png(img: np.ndarray, path: str | os.PathLike) -> None:
    from PIL import Image

    Image.fromarray(img).save(str(path))


# ---- command line ------------------------------------------------------------------------------
@dataclass
class RenderArgs:
    body: str | None = key(
        None, "body JSON, run directory, or a predefined body (`cheetah`, `reacher`)", shown="required", text="any"
    )
    out: str | None = key(
        None, "`.png` or `.mp4`; the folder must exist", shown="`<body>.png`, `<run>/gallery.png`", text="any"
    )
    episodes: int = key(2, "video: random-primitive episodes, played one after the other", lo=1, hi=100)
    seed: int = key(0, "video: the seed of the primitives, start noise and terrain", lo=0, hi=2**31 - 1)
    width: int = key(640, "pixels, even (H.264); a gallery tile is half of it", lo=64, hi=3840)
    height: int = key(480, "pixels, even (H.264); a gallery tile is half of it", lo=64, hi=2160)
    top: int = key(6, "gallery: the run's best k bodies", lo=1, hi=30)
    cols: int = key(3, "gallery: columns", lo=1, hi=10)
    every: int = key(2, "video: simulation steps per frame", lo=1, hi=100)
    fps: int | None = key(
        None, "video: frames per second (default `1 / (every * timestep)`, 50 in 2d)", shown="real time", lo=1, hi=240
    )
    terrain: bool = key(True, "video: the scenario's terrain (fresh box columns from `seed`); false = flat ground")


KEYS = specs(RenderArgs)
SUFFIXES = (".png", ".mp4")


def _out_path(src, out: str | None) -> Path:
    if out is None:
        return RunDir(src.run_dir).gallery if src.run_dir is not None else src.path.with_suffix(".png")
    p = Path(out)
    if p.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"out: {out!r} must end in one of {', '.join(SUFFIXES)}")
    if not p.parent.exists():
        raise ConfigError(f"out: folder {p.parent} does not exist")
    return p


def _run(words: list[str]) -> int:
    a = parse_words(RenderArgs, words)
    for k in ("width", "height"):
        if getattr(a, k) % 2:
            raise ConfigError(f"{k}: {getattr(a, k)} must be even (H.264 needs even frame sizes)")
    src = load_source(a.body)
    out = _out_path(src, a.out)
    try:
        if out.suffix.lower() == ".mp4":
            e = src.entries[0]
            n = body_video(e.body, src.scenario, out, a.episodes, a.seed, a.width, a.height, a.every, a.terrain, a.fps)
            print(f"wrote {out}: {n} frames of {e.title()}")
        elif src.run_dir is not None:
            ents = src.top(a.top)
            img = gallery(
                ents,
                src.scenario,
                a.cols,
                (a.width // 2 // 2 * 2, a.height // 2 // 2 * 2),
                title=f"{src.run_dir.name}: top {len(ents)} of {len(src.entries)} bodies ({src.scenario.name})",
            )
            save_png(img, out)
            print(f"wrote {out}: gallery of {len(ents)} bodies")
        else:
            e = src.entries[0]
            save_png(body_image(e.body, src.scenario, a.width, a.height, title=e.title()), out)
            print(f"wrote {out}: {e.title()}")
    except RenderError as exc:
        print(f"error: render: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"error: out: writing {out} failed: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return main_guard(_run, argv, __doc__, KEYS)


__all__ = [
    "Offscreen",
    "RenderError",
    "body_image",
    "body_video",
    "camera_for",
    "caption",
    "decorate",
    "gallery",
    "gl_backend",
    "render_recording",
    "save_png",
    "frames_per_episode",
]

if __name__ == "__main__":
    sys.exit(main())
