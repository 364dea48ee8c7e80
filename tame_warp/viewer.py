"""Replay recorded rollouts of a population in Newton's viewers.

    python -m tame_warp.viewer body=runs/2d-tame-s0 top=6              # live 3D scene: http://127.0.0.1:8080
    python -m tame_warp.viewer body=runs/2d-tame-s0 viser=replay.viser # a replay file, opened later with play=
    python -m tame_warp.viewer body=runs/2d-tame-s0 usd=replay.usda    # USD export (Omniverse, usdview, Blender)
    python -m tame_warp.viewer play=replay.viser                       # serve a replay file: no run, no simulation

The population (a run's top-k bodies, or one body JSON) runs random-primitive episodes with MuJoCo
(`trajectory.record`: qpos at every frame); the same population MJCF is loaded into Newton with
`newton.ModelBuilder.add_mjcf`, and every frame the MuJoCo body poses are written into Newton's
`State.body_q` and logged to `newton.viewer.ViewerViser` (a live scene in the browser and in
Jupyter) or `newton.viewer.ViewerUSD`. Servers bind to 127.0.0.1 only (Viser's default is every
interface); reach a remote machine through an SSH tunnel (``ssh -L 8080:127.0.0.1:8080``).
"""

from __future__ import annotations

import signal
import socket
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .cli import main_guard
from .runs import load_source
from .scenarios import ConfigError
from .schema import key, parse_words, specs
from .trajectory import Recording, record

HOST = "127.0.0.1"


@dataclass
class NewtonScene:
    """A Newton model of a recording's population and the map from its bodies to MuJoCo's."""

    model: Any  # newton.Model (newton is imported when a viewer is made)
    state: Any  # newton.State whose body_q is written every frame
    mj_body: np.ndarray  # (newton body_count,) MuJoCo body id of each Newton body
    rec: Recording
    data: mujoco.MjData

    def set_frame(self, episode: int, frame: int) -> None:
        """Newton body poses of one recorded frame (MuJoCo forward kinematics of its qpos)."""
        d = self.rec.poses(episode, frame, self.data)
        q = np.concatenate([d.xpos[self.mj_body], d.xquat[self.mj_body][:, [1, 2, 3, 0]]], axis=1)  # wxyz -> xyzw
        self.state.body_q.assign(q.astype(np.float32))


def newton_scene(rec: Recording, decorate: bool = True) -> NewtonScene:
    """Load the recording's population MJCF into Newton (ModelBuilder.add_mjcf, CPU device)."""
    import newton
    import warp as wp

    wp.config.quiet = True  # type: ignore[attr-defined]  # a runtime setting Warp's stubs omit
    if decorate:  # the renderer's colours, so both viewers show the same bodies
        from .render import decorate as _decorate

        _decorate(rec.pm)
    xml = rec.pm.spec.to_xml()
    builder = newton.ModelBuilder()
    builder.add_mjcf(xml, parse_sites=False)
    with warnings.catch_warnings():
        # with terrain.form=hfield every slot has its own height field; Newton only draws them here
        warnings.filterwarnings("ignore", message="Heightfield-vs-heightfield")
        model = builder.finalize(device="cpu")
    names = [label.rsplit("/", 1)[-1] for label in model.body_label]
    m = rec.pm.model
    ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in names], dtype=np.int64)
    if (ids < 0).any():
        missing = names[int(np.flatnonzero(ids < 0)[0])]
        raise RuntimeError(f"newton body {missing!r} has no MuJoCo body of that name")
    return NewtonScene(model, model.state(), ids, rec, mujoco.MjData(m))


def camera_pose(rec: Recording) -> tuple[np.ndarray, float, float]:
    """(position, pitch deg, yaw deg) of a camera that sees the whole population from the side."""
    pm = rec.pm
    starts = pm.slot_origin[[s for s, b in enumerate(pm.bodies) if b is not None]]
    centre = starts.mean(0) + np.array([0.0, 0.0, 0.3])
    span = float(np.ptp(starts[:, 1])) + 2.0
    if pm.scenario.morphology.root == "fixed_base":
        front = np.array([0.35, 0.6, -0.75])
        centre[0] += 0.6
    elif pm.scenario.morphology.root == "planar":
        front = np.array([0.45, 0.8, -0.4])
    else:
        front = np.array([0.6, 0.6, -0.5])
    front /= np.linalg.norm(front)
    dist = 0.7 * span + 1.5
    pos = centre - front * dist
    pitch = float(np.degrees(np.arcsin(front[2])))
    yaw = float(np.degrees(np.arctan2(front[1], front[0])))
    return pos, pitch, yaw


def replay(
    viewer, scene: NewtonScene, loops: int = 1, realtime: bool = False, stop: threading.Event | None = None
) -> int:
    """Log every frame of every episode to `viewer` (`loops` times; 0 = until `stop` is set or the
    viewer closes). Returns the frames logged."""
    rec = scene.rec
    n, t, k = 0, 0.0, 0
    while loops == 0 or k < loops:
        for e in range(rec.episodes):
            for f in range(rec.frames):
                if (stop is not None and stop.is_set()) or not viewer.is_running():
                    return n
                scene.set_frame(e, f)
                viewer.begin_frame(t)
                viewer.log_state(scene.state)
                viewer.end_frame()
                n += 1
                t += rec.frame_dt
                if realtime:
                    time.sleep(rec.frame_dt)
        k += 1
    return n


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def viser_viewer(scene: NewtonScene, port: int | None = None, record_to: str | None = None, verbose: bool = False):
    """A `newton.viewer.ViewerViser` on 127.0.0.1 showing `scene`, its camera on the population."""
    import newton

    v = newton.viewer.ViewerViser(
        host=HOST, port=port or free_port(), verbose=verbose, record_to_viser=record_to, label="tame_warp"
    )
    v.set_model(scene.model)
    pos, pitch, yaw = camera_pose(scene.rec)
    v.set_camera(pos, pitch, yaw)  # type: ignore[arg-type]  # Newton takes any 3-sequence
    return v


def record_viser(scene: NewtonScene, path: str | Path) -> int:
    """Write a Viser replay file of every recorded frame (played back by `play`); returns frames."""
    v = viser_viewer(scene, record_to=str(path))
    try:
        n = replay(v, scene)
    finally:
        v.close()  # saves the recording
    return n


def export_usd(scene: NewtonScene, path: str | Path) -> int:
    """Write every recorded frame to a USD stage with `newton.viewer.ViewerUSD`; returns frames."""
    import newton

    fps = max(1, round(1.0 / scene.rec.frame_dt))
    v = newton.viewer.ViewerUSD(str(path), fps=fps, num_frames=None)
    try:
        v.set_model(scene.model)
        n = replay(v, scene)
    finally:
        v.close()
    return n


def play_server(path: str | Path, port: int | None = None):
    """Serve the Viser client shipped with viser and the replay file on 127.0.0.1 in a thread.
    Returns (server, url); ``server.shutdown()`` stops it."""
    import newton

    data = Path(path).read_bytes()
    client = str(newton.viewer.ViewerViser.get_viser_client_dir())

    class Handler(SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=client, **kw)

        def do_GET(self):
            if self.path.split("?")[0] == "/recording.viser":
                self.send_response(200)
                self.send_header("Content-Type", "application/octet-stream")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)
            else:
                super().do_GET()

        def log_message(self, *args):
            pass

    Handler.extensions_map = {
        **SimpleHTTPRequestHandler.extensions_map,
        ".js": "application/javascript",
        ".wasm": "application/wasm",
        ".viser": "application/octet-stream",
    }
    server = ThreadingHTTPServer((HOST, port or free_port()), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://{HOST}:{server.server_address[1]}/?playbackPath=recording.viser"


# ---- command line ------------------------------------------------------------------------------
@dataclass
class ViewerArgs:
    body: str | None = key(
        None,
        "body JSON, run directory (its best `top` bodies side by side, as in one "
        "population model) or a predefined body (`cheetah`, `reacher`)",
        shown="required",
        text="any",
    )
    top: int = key(6, "a run: how many of its best bodies", lo=1, hi=30)
    episodes: int = key(2, "random-primitive episodes, one after the other (as for `render` videos)", lo=1, hi=100)
    seed: int = key(0, "the seed of the primitives, start noise and terrain", lo=0, hi=2**31 - 1)
    every: int = key(2, "simulation steps per frame", lo=1, hi=100)
    terrain: bool = key(True, "the scenario's terrain (false: flat ground)")
    viser: str | None = key(None, "write a Viser replay file (`.viser`) and exit", shown="none", text="any")
    usd: str | None = key(None, "write a USD stage (`.usd`, `.usda`, `.usdc`) and exit", shown="none", text="any")
    serve: bool | None = key(
        None,
        "live viewer at http://127.0.0.1:<port>, replaying the episodes in a loop in real time until Ctrl-C",
        shown="true when neither `viser` nor `usd`",
    )
    port: int = key(8080, "the live viewer's or `play`'s port", lo=1024, hi=65535)
    play: str | None = key(
        None,
        "serve a replay file written with `viser=`: nothing is simulated, no run directory needed",
        shown="none",
        text="any",
    )


KEYS = specs(ViewerArgs)


def _check_out(key: str, path: str | None, suffixes: tuple[str, ...]) -> None:
    if path is None:
        return
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ConfigError(f"{key}: {path!r} must end in one of {', '.join(suffixes)}")
    if not p.parent.exists():
        raise ConfigError(f"{key}: folder {p.parent} does not exist")


def _wait_forever(msg: str) -> None:
    """Block until Ctrl-C or SIGTERM (both end in a clean shutdown)."""

    def _stop(signum, frame):
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _stop)
    print(msg, flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass


def _run(words: list[str]) -> int:
    a = parse_words(ViewerArgs, words)
    if a.play is not None:
        if a.body is not None:
            raise ConfigError("play: plays a replay file; give it without body=")
        if not Path(a.play).is_file():
            raise ConfigError(f"play: no such file: {a.play}")
        server, url = play_server(a.play, a.port)
        _wait_forever(f"replay of {a.play} at {url}  (Ctrl-C stops)")
        server.shutdown()
        return 0
    _check_out("viser", a.viser, (".viser",))
    _check_out("usd", a.usd, (".usd", ".usda", ".usdc"))
    serve = a.serve if a.serve is not None else (a.viser is None and a.usd is None)
    src = load_source(a.body)
    entries = src.top(a.top)
    rec = record(
        [e.body for e in entries],
        src.scenario,
        a.episodes,
        np.random.default_rng(a.seed),
        flat=not a.terrain,
        every=a.every,
    )
    scene = newton_scene(rec)
    what = f"{len(entries)} bodies x {rec.episodes} episodes x {rec.frames} frames"
    if a.viser:
        n = record_viser(scene, a.viser)
        print(f"wrote {a.viser}: {n} frames ({what}); open it with: python -m tame_warp.viewer play={a.viser}")
    if a.usd:
        n = export_usd(scene, a.usd)
        print(f"wrote {a.usd}: {n} frames ({what})")
    if serve:
        v = viser_viewer(scene, a.port)
        stop = threading.Event()
        th = threading.Thread(target=replay, args=(v, scene, 0, True, stop), daemon=True)
        th.start()
        _wait_forever(f"live viewer of {what} at http://{HOST}:{a.port}  (Ctrl-C stops)")
        stop.set()
        th.join(timeout=5)
        v.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return main_guard(_run, argv, __doc__, KEYS)


if __name__ == "__main__":
    sys.exit(main())
