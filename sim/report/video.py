"""Offscreen rendering of rollouts to MP4, with path overlays.

:class:`VideoRenderer` renders the scene from a named camera with :class:`mujoco.Renderer`
(headless OpenGL: ``MUJOCO_GL=egl`` unless the user chose a backend, falling back to
OSMesa when EGL cannot start) and streams frames to an H.264 MP4 through imageio-ffmpeg.
Overlays, drawn into the scene each frame (base frame):

* the achieved tool path so far, a wide blue line;
* the planned tool path (the trajectory's nodes), a thin yellow line, visible ahead of
  the tool and wherever the achieved path departs from it;
* the via points, spheres of the hit tolerance's radius (at least 12 mm), red until the tool has come
  within the tolerance during the via point's time window, then green;
* the goal, a translucent purple sphere of the same radius.

Text (:class:`Annotator`), drawn on each captured frame with Pillow: a caption band (skill,
scene k of K, robot, method, sim time), a legend of the overlays, and, once the rollout's
verdict is known, :meth:`VideoRenderer.finish` holds the last frame for
:data:`VERDICT_HOLD_S` with the verdict and the first failed check. Pillow on the read-back
frame rather than MuJoCo's ``mjr_overlay``: :class:`mujoco.Renderer` keeps its
``MjrContext`` private and reads pixels inside ``render()``, so ``mjr_overlay`` would mean
re-implementing the renderer's GL read-back; drawing on the numpy frame works on every GL
backend (EGL, OSMesa), gives antialiased TrueType text (matplotlib's DejaVu Sans, shipped
with matplotlib, as Pillow is) and is testable on the frame itself.

Example::

    from sim.scene.arena import CameraPose
from sim.scene.scene import Scene
    scene = Scene()
    with VideoRenderer(scene, "out.mp4", camera="side") as video:
        video.capture()          # one frame of the current state
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import mujoco
import imageio_ffmpeg
import numpy as np
from mujoco.rendering.classic import gl_context
from PIL import Image, ImageDraw, ImageFont

from mccb.output import no_space
from sim.exceptions import RenderingUnavailableError, SimError, SimInputError
from sim.gl import USER_GL
from sim.robot.assets import robot_label as _model_label
from sim.scene.arena import CameraPose
from sim.scene.scene import Scene
from sim.verdict.checks import verdict_line

__all__ = ["VideoRenderer", "Annotator", "make_renderer", "robot_label", "check_mp4", "VERDICT_HOLD_S", "PLANNED_RGBA",
           "ACHIEVED_RGBA", "VIA_MISS_RGBA", "VIA_HIT_RGBA", "VIA_MIN_RADIUS"]

PLANNED_RGBA = np.array([1.0, 0.85, 0.1, 1.0], dtype=np.float32)
ACHIEVED_RGBA = np.array([0.1, 0.45, 1.0, 1.0], dtype=np.float32)
VIA_MISS_RGBA = np.array([0.95, 0.15, 0.1, 1.0], dtype=np.float32)
VIA_HIT_RGBA = np.array([0.1, 0.9, 0.2, 1.0], dtype=np.float32)
GOAL_RGBA = np.array([0.62, 0.2, 0.9, 0.55], dtype=np.float32)
#: Smallest drawn radius of a via sphere (m), so it stays visible from afar.
VIA_MIN_RADIUS = 0.012
LINE_WIDTH_PX = 2.0
#: At most this many segments of the achieved path are drawn.
MAX_PATH_SEGMENTS = 600
#: Multisample anti-aliasing of a video's frames (see :class:`VideoRenderer`).
DEFAULT_SAMPLES = 0
#: Seconds the last frame is held at the end of a video, showing the verdict.
VERDICT_HOLD_S = 1.0
PASS_RGB = (25, 135, 60)
FAIL_RGB = (200, 35, 30)


def _font(size: int, bold: bool = False):
    """Matplotlib's DejaVu Sans (always installed with matplotlib) at ``size`` px."""
    import matplotlib  # deferred: only its font files are needed, and only once a video is captioned

    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name), size)


def robot_label(scene: Scene) -> str:
    """A short name of the scene's robot: its adapter's name, or its MJCF's file name."""
    robot = scene.robot
    name = (getattr(getattr(robot, "adapter", None), "name", None) or getattr(robot, "name", None)
            or getattr(getattr(robot, "spec", None), "name", None))
    if name:
        return str(name)
    return _model_label(robot.source)


class Annotator:
    """Draws the caption band, the legend and the verdict banner on frames (RGB uint8).

    Regions (pixels): the caption band is the top :attr:`band_h` rows; the verdict banner
    the :attr:`band_h` rows under it; the legend a box in the bottom-left corner,
    :attr:`legend_box` = ``(x0, y0, x1, y1)``.
    """

    def __init__(self, width: int, height: int, caption: str, with_via: bool, with_goal: bool = False):
        self.width, self.height = width, height
        self.size = max(10, round(height / 32))
        self.font = _font(self.size)
        self.bold = _font(self.size, bold=True)
        self.band_h = round(self.size * 1.7)
        self.caption = caption
        layer = Image.new("RGBA", (width, height), (0, 0, 0, 0))
        draw = ImageDraw.Draw(layer)
        draw.rectangle((0, 0, width, self.band_h), fill=(0, 0, 0, 150))
        pad = round(self.size * 0.5)
        draw.text((pad, self.band_h / 2), caption, font=self.font, fill=(255, 255, 255, 255), anchor="lm")
        entries = [("line", PLANNED_RGBA, 2, "planned path"), ("line", ACHIEVED_RGBA, 4, "achieved path")]
        if with_via:
            entries += [("dot", VIA_MISS_RGBA, 0, "via point, not yet hit"), ("dot", VIA_HIT_RGBA, 0, "via point hit")]
        if with_goal:
            entries += [("dot", GOAL_RGBA, 0, "goal")]
        row = round(self.size * 1.35)
        swatch = round(self.size * 1.8)
        text_w = max(draw.textlength(e[3], font=self.font) for e in entries)
        box_w = int(pad * 3 + swatch + text_w)
        box_h = int(pad * 2 + row * len(entries))
        x0, y1 = pad, height - pad
        y0 = y1 - box_h
        self.legend_box = (x0, y0, x0 + box_w, y1)
        draw.rounded_rectangle(self.legend_box, radius=pad, fill=(0, 0, 0, 140))
        for i, (kind, rgba, w, label) in enumerate(entries):
            cy = y0 + pad + row * i + row / 2
            rgb = tuple(int(255 * c) for c in rgba[:3]) + (255,)
            sx = x0 + pad
            if kind == "line":
                draw.line((sx, cy, sx + swatch, cy), fill=rgb, width=w)
            else:
                r = self.size * 0.4
                draw.ellipse((sx + swatch / 2 - r, cy - r, sx + swatch / 2 + r, cy + r), fill=rgb)
            draw.text((sx + swatch + pad, cy), label, font=self.font, fill=(255, 255, 255, 255), anchor="lm")
        # Blend only where the layer draws (the band and the legend), premultiplied, in numpy.
        rgba = np.asarray(layer, dtype=np.float32) / 255.0
        self._regions = []
        for y0_, y1_, x0_, x1_ in ((0, self.band_h + 1, 0, width),
                                   (self.legend_box[1], self.legend_box[3] + 1, self.legend_box[0],
                                    self.legend_box[2] + 1)):
            alpha = rgba[y0_:y1_, x0_:x1_, 3:4]
            self._regions.append(((slice(y0_, y1_), slice(x0_, x1_)), 1.0 - alpha,
                                  255.0 * rgba[y0_:y1_, x0_:x1_, :3] * alpha))
        self._clock_w = int(draw.textlength("t = 000.00 s", font=self.font)) + 2 * pad

    def __call__(self, frame: np.ndarray, t: float, verdict: tuple[bool, str] | None = None) -> np.ndarray:
        out = np.array(frame, dtype=np.uint8, copy=True)
        for box, keep, add in self._regions:
            out[box] = (out[box] * keep + add).astype(np.uint8)
        pad = round(self.size * 0.5)
        x0 = self.width - self._clock_w
        clock = Image.fromarray(out[:self.band_h, x0:])
        ImageDraw.Draw(clock).text((self._clock_w - pad, self.band_h / 2), f"t = {t:5.2f} s", font=self.font,
                                   fill=(255, 255, 255), anchor="rm")
        out[:self.band_h, x0:] = np.asarray(clock)
        if verdict is not None:
            ok, text = verdict
            banner = Image.new("RGB", (self.width, self.band_h), PASS_RGB if ok else FAIL_RGB)
            draw = ImageDraw.Draw(banner)
            font = self.bold
            while draw.textlength(text, font=font) > self.width - 2 * pad and len(text) > 8:
                text = text[:-5] + "..."
            draw.text((self.width / 2, self.band_h / 2), text, font=font, fill=(255, 255, 255), anchor="mm")
            out[self.band_h:2 * self.band_h] = np.asarray(banner)
        return out

_EYE3 = np.eye(3).reshape(-1)


def _use_backend(name: str) -> None:
    """Make :class:`mujoco.Renderer` create its OpenGL context with backend ``name``.

    MuJoCo picks its backend from ``MUJOCO_GL`` when ``mujoco`` is first imported, which
    may have happened before :mod:`sim` set it; the choice is made here explicitly.
    PyOpenGL binds its platform (``PYOPENGL_PLATFORM``) on first import, so switching
    after a failed attempt also drops the already-imported ``OpenGL`` modules.
    """
    if name not in ("egl", "osmesa"):
        return  # glfw / glx / ...: leave MuJoCo's own choice
    if os.environ.get("PYOPENGL_PLATFORM", name) != name:
        for mod in [m for m in sys.modules if m == "OpenGL" or m.startswith("OpenGL.")]:
            del sys.modules[mod]
    os.environ["PYOPENGL_PLATFORM"] = name
    if name == "egl":
        from mujoco.egl import GLContext  # deferred: the backend is chosen at run time, and each loads its library
    else:
        from mujoco.osmesa import GLContext  # deferred: as above
    gl_context.GLContext = GLContext


#: Probe run in a child process: can ``MUJOCO_GL=<argv[1]>`` create a context? (Only mujoco imported.)
_PROBE = """
import os, sys
name = sys.argv[1]
if name in ("egl", "osmesa"):
    os.environ["PYOPENGL_PLATFORM"] = name
import mujoco
from mujoco.rendering.classic import gl_context
if name == "egl":
    from mujoco.egl import GLContext
    gl_context.GLContext = GLContext
elif name == "osmesa":
    from mujoco.osmesa import GLContext
    gl_context.GLContext = GLContext
mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
"""
#: The backend that worked in this process, once found.
_BACKEND: str | None = None


def _probe(backend: str) -> str | None:
    """None when ``backend`` can start an OpenGL context, else why not.

    The probe runs in a child process because a failed context creation leaves
    MuJoCo's GL loader unusable for the rest of the process (a second attempt with
    another backend aborts the interpreter), so backends cannot be tried in turn here.
    """
    env = {**os.environ, "MUJOCO_GL": backend}
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE, backend], capture_output=True, text=True,
                              env=env, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    if proc.returncode == 0:
        return None
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer` on the user's ``MUJOCO_GL`` or EGL, else OSMesa.

    The first backend that can start (see :func:`_probe`) is remembered for the process.

    Raises:
        RenderingUnavailableError: neither backend could create an OpenGL context.
    """
    global _BACKEND
    if _BACKEND is None:
        first = (USER_GL or "egl").lower()
        errors = []
        for backend in dict.fromkeys([first, "osmesa"]):
            why = _probe(backend)
            if why is None:
                _BACKEND = backend
                break
            errors.append(f"{backend}: {why}")
        else:
            raise RenderingUnavailableError(
                "cannot start offscreen OpenGL (" + "; ".join(errors) + "); install Mesa's EGL "
                "(libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL"
            )
    _use_backend(_BACKEND)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the backends raise various types
        raise RenderingUnavailableError(f"cannot start offscreen OpenGL ({_BACKEND}: {exc})") from exc


class VideoRenderer:
    """Renders frames of ``scene`` from ``camera`` and writes them to ``path`` (MP4).

    Args:
        scene: the scene whose ``data`` is drawn.
        path: output MP4 file, or ``None`` to only render (:meth:`capture` returns frames).
        width, height: frame size in pixels (even numbers).
        fps: frames per second of the video; during a rollout one frame is rendered per
            ``1/fps`` seconds of simulated time.
        camera: a camera name of the scene, or a :class:`~sim.scene.arena.CameraPose` (a free camera).
        annotate: draw the caption, legend and verdict (:class:`Annotator`) on the frames.
        samples: multisample anti-aliasing of the offscreen frames (MuJoCo's ``offsamples``); the
            default 0 renders 2.5x faster in software OpenGL (llvmpipe: 23 against 55-67 ms a
            640x480 frame, measured side by side), at the cost of slightly jagged edges, which the
            video's compression softens; 4 is MuJoCo's own default.
    """

    def __init__(self, scene: Scene, path: str | Path | None = None, *, width: int = 640,
                 height: int = 480, fps: int = 30, camera: "str | CameraPose" = "front", annotate: bool = True,
                 samples: int = DEFAULT_SAMPLES):
        if width < 16 or height < 16 or width % 2 or height % 2:
            raise SimInputError(f"video size must be even and at least 16x16 pixels, got {width}x{height}")
        if not (isinstance(fps, int) and fps > 0):
            raise SimInputError(f"fps must be a positive integer, got {fps!r}")
        self.scene = scene
        self.camera_id = _camera(scene, camera)
        self.width, self.height, self.fps = width, height, fps
        self.path = None if path is None else Path(path)
        if isinstance(samples, bool) or not isinstance(samples, int) or not 0 <= samples <= 16:
            raise SimInputError(f"samples (the video's anti-aliasing) must be a whole number 0 to 16, got {samples!r}")
        quality = scene.model.vis.quality
        kept, quality.offsamples = quality.offsamples, samples  # read once, when the renderer's context is made
        try:
            self.renderer = make_renderer(scene.model, width, height)
        finally:
            quality.offsamples = kept
        self._writer = None
        self.frames_written = 0
        self._next_t = 0.0
        self._planned = np.zeros((0, 3))
        self._via = np.zeros((0, 3))
        self._windows: list[tuple[float, float]] = []
        self._via_hit: list[bool] = []
        self._tolerance = 0.01
        self._goal: np.ndarray | None = None
        self._achieved: list[np.ndarray] = []
        self.annotate = annotate
        self._caption: dict = {}
        self._annotator: Annotator | None = None
        self._t = 0.0
        self._last_frame: np.ndarray | None = None

    # -- text ---------------------------------------------------------------------------
    def set_caption(self, *, scene: int | None = None, n_scenes: int | None = None,
                    method: str | None = None, robot: str | None = None) -> None:
        """What the caption names besides the skill: scene ``scene`` (``scene_0k``) of ``n_scenes``, method, robot."""
        self._caption = {"scene": scene, "n_scenes": n_scenes, "method": method, "robot": robot}
        self._annotator = None

    def caption_text(self) -> str:
        """``skill · scene_0k (K scenes) · robot · method`` (the parts that are known)."""
        c = self._caption
        layout = self.scene.layout
        parts = [layout.skill if layout is not None else "no skill"]
        if c.get("scene") is not None:  # named as its files and the report's table name it
            parts.append(f"scene_{c['scene']:02d}" + (f" ({c['n_scenes']} scenes)" if c.get("n_scenes") else ""))
        parts.append(c.get("robot") or robot_label(self.scene))
        if c.get("method"):
            parts.append(str(c["method"]))
        return " \u00b7 ".join(parts)

    def _annotated(self, frame: np.ndarray, verdict: tuple[bool, str] | None = None) -> np.ndarray:
        if not self.annotate:
            return frame
        if self._annotator is None:
            self._annotator = Annotator(self.width, self.height, self.caption_text(), len(self._via) > 0,
                                        with_goal=self._goal is not None)
        return self._annotator(frame, self._t, verdict)

    # -- overlays -----------------------------------------------------------------------
    def set_paths(self, planned: np.ndarray, via_targets: np.ndarray | None = None,
                  via_windows: Sequence[tuple[float, float]] = (), tolerance: float = 0.01,
                  goal: np.ndarray | None = None) -> None:
        """Planned path (T, 3), via targets (k, 3) with their time windows and the goal (3,), base frame."""
        self._goal = None if goal is None else np.asarray(goal, float).reshape(3)
        self._planned = np.asarray(planned, float).reshape(-1, 3)
        self._via = np.zeros((0, 3)) if via_targets is None else np.asarray(via_targets, float).reshape(-1, 3)
        self._windows = list(via_windows)
        self._via_hit = [False] * len(self._via)
        self._tolerance = tolerance

    def _add_geom(self, gtype: int, size, pos, rgba) -> mujoco.MjvGeom | None:
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, gtype, np.asarray(size, float), np.asarray(pos, float),
                            np.eye(3).reshape(-1), rgba)
        scn.ngeom += 1
        return g

    # -- overlay polylines, drawn incrementally (begin) ---------------------------------
    # mjv_updateScene refills the scene's first ``ngeom`` geoms every frame and leaves the
    # slots above untouched. The overlay lives in those slots: the planned path and the via
    # spheres first (written once), then the achieved path, which only appends its newest
    # segment each frame -- O(1) work a frame instead of redrawing the whole path
    # (quadratic in the video's length). Whenever the model's geom count differs from the
    # frame before, everything is written again. Depth testing decides which line shows
    # where the two paths cross; the achieved path is drawn wider, so it covers the plan
    # where the tool followed it and the plan shows ahead of the tool and where it strays.
    # Past MAX_PATH_SEGMENTS the achieved path keeps every other vertex (rewritten once)
    # and then every second new one, plus a last segment to the tool's current position.
    def _add_segment(self, a, b, rgba: np.ndarray, width: float) -> bool:
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return False
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), _EYE3, rgba)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)
        scn.ngeom += 1
        return True

    def _add_polyline(self, points: np.ndarray, rgba: np.ndarray, width: float = LINE_WIDTH_PX) -> int:
        """Append ``points``' segments to the scene; return how many fitted."""
        n = 0
        for a, b in zip(points[:-1], points[1:]):
            if not self._add_segment(a, b, rgba, width):
                break
            n += 1
        return n

    def _kept_vertices(self) -> list[np.ndarray]:
        """The achieved path's drawn vertices: every ``stride``-th frame position, halved past the cap."""
        kept = self._path_kept
        while self._path_seen < len(self._achieved):
            if self._path_seen % self._path_stride == 0:
                kept.append(self._achieved[self._path_seen])
            self._path_seen += 1
            if len(kept) > MAX_PATH_SEGMENTS + 1:
                kept[:] = kept[::2]
                self._path_stride *= 2
                self._path_drawn = 0  # the slots hold the old vertices: rewrite them
        return kept

    def _draw_overlays(self) -> None:
        scn = self.renderer.scene
        base = scn.ngeom
        source = (id(self._planned), id(self._via), self._tolerance)  # set_paths gives new arrays
        if base != getattr(self, "_overlay_base", None) or source != getattr(self, "_overlay_source", None):
            self._overlay_base, self._overlay_source, self._path_drawn = base, source, 0
            if len(self._planned) > 1:
                self._add_polyline(self._planned, PLANNED_RGBA)
            self._overlay_via = []
            for p in self._via:
                g = self._add_geom(mujoco.mjtGeom.mjGEOM_SPHERE, [max(self._tolerance, VIA_MIN_RADIUS), 0, 0], p,
                                   VIA_MISS_RGBA)
                if g is not None:
                    self._overlay_via.append(g)
            if self._goal is not None:  # where the motion must end, within the goal tolerance
                self._add_geom(mujoco.mjtGeom.mjGEOM_SPHERE, [max(self._tolerance, VIA_MIN_RADIUS), 0, 0], self._goal,
                               GOAL_RGBA)
            self._overlay_static = scn.ngeom - base
        for g, hit in zip(self._overlay_via, self._via_hit):
            g.rgba[:] = VIA_HIT_RGBA if hit else VIA_MISS_RGBA
        if not hasattr(self, "_path_kept"):
            self._path_kept, self._path_seen, self._path_stride = [], 0, 1
        kept = self._kept_vertices()
        scn.ngeom = self._overlay_base + self._overlay_static + self._path_drawn
        self._path_drawn += self._add_polyline(kept[self._path_drawn:], ACHIEVED_RGBA, 2 * LINE_WIDTH_PX)
        if len(self._achieved) > 1 and kept and self._achieved[-1] is not kept[-1]:
            self._add_segment(kept[-1], self._achieved[-1], ACHIEVED_RGBA, 2 * LINE_WIDTH_PX)  # up to the tool
    # -- overlay polylines, drawn incrementally (end) -----------------------------------

    # -- frames -------------------------------------------------------------------------
    def capture(self) -> np.ndarray:
        """Render the scene's current state with overlays; write it when a path is set."""
        self.renderer.update_scene(self.scene.data, camera=self.camera_id)
        self._draw_overlays()
        frame = self._annotated(self.renderer.render())
        self._last_frame = frame
        if self.path is not None:
            self._write(frame)
        return frame

    def finish(self, report: dict) -> None:
        """Hold the last frame for :data:`VERDICT_HOLD_S` showing the report's verdict.

        The banner says ``PASSED``, or ``FAILED`` with the first failed check (name, value,
        limit; see :func:`sim.verdict.checks.verdict_line`). Nothing happens without a path.
        """
        if self.path is None or self.renderer is None:
            return
        self.renderer.update_scene(self.scene.data, camera=self.camera_id)
        self._draw_overlays()
        frame = self._annotated(self.renderer.render(), (bool(report.get("success")), verdict_line(report)))
        for _ in range(max(1, round(VERDICT_HOLD_S * self.fps))):
            self._write(frame)

    def _write(self, frame: np.ndarray) -> None:
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio_ffmpeg.write_frames(
                str(self.path), (self.width, self.height), fps=self.fps, codec="libx264",
                pix_fmt_out="yuv420p", quality=7, macro_block_size=2, output_params=["-preset", "veryfast"],
                ffmpeg_log_level="quiet",  # its failures are ours to report (_encoder_error, check_mp4), in one line
            )
            self._writer.send(None)
            # imageio-ffmpeg keeps the encoder's process in its generator: its exit status is read from
            # there at close, when the generator shows it
            self._ffmpeg = (getattr(self._writer, "gi_frame", None) and self._writer.gi_frame.f_locals.get("p"))
        try:
            self._writer.send(np.ascontiguousarray(frame))
        except OSError as exc:  # ffmpeg stopped reading: it could not write the file
            self._writer = None
            raise _encoder_error(self.path, exc) from None
        self.frames_written += 1

    def on_tick(self, k: int, t: float, rollout) -> None:
        """Tracker callback: update overlays every tick, render one frame per ``1/fps`` s."""
        p = rollout.achieved[k]
        for i, (target, (lo, hi)) in enumerate(zip(self._via, self._windows)):
            if not self._via_hit[i] and lo - 1e-9 <= t <= hi + 1e-9 and np.linalg.norm(p - target) <= self._tolerance:
                self._via_hit[i] = True
        if t + 1e-9 >= self._next_t:
            self._t = t
            self._achieved.append(p.copy())
            self.capture()
            self._next_t += 1.0 / self.fps

    def close(self) -> None:
        """Finish the MP4 file (its container closed and checked, :func:`check_mp4`) and free the OpenGL context.

        Raises:
            NoSpaceError: the disk filled up while the video was written.
            SimError: the encoder failed, or left the container incomplete.
        """
        writer, self._writer = self._writer, None
        try:
            if writer is not None:
                writer.close()
                code = getattr(getattr(self, "_ffmpeg", None), "returncode", 0)
                if code:
                    raise _encoder_error(self.path, OSError(f"ffmpeg exited with status {code}"))
                try:
                    check_mp4(self.path)
                except SimError as exc:
                    # with imageio-ffmpeg 0.5 (its ffmpeg) a disk that fills up gives no failed exit status
                    # above, only a file cut short (no moov box): the full disk shows here
                    full = _encoder_error(self.path, exc)
                    raise (full if isinstance(full, OSError) else exc) from None
        finally:
            if self.renderer is not None:
                self.renderer.close()
                self.renderer = None

    def abort(self) -> None:
        """Stop writing without checking the file (the rollout failed: the video is not kept)."""
        writer, self._writer = self._writer, None
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.close()
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> "VideoRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _camera(scene: Scene, camera: "str | CameraPose") -> "int | mujoco.MjvCamera":
    """The id of a named camera of ``scene``, or a free :class:`mujoco.MjvCamera` at ``camera``'s pose."""
    if not isinstance(camera, CameraPose):
        return scene.camera_id(camera)
    free = mujoco.MjvCamera()
    free.type = mujoco.mjtCamera.mjCAMERA_FREE
    free.azimuth, free.elevation, free.distance = camera.azimuth, camera.elevation, camera.distance
    free.lookat[:] = camera.lookat
    return free


def _encoder_error(path: Path, exc: BaseException) -> Exception:
    """What went wrong when the encoder could not write ``path``: a full disk, or the encoder's own failure."""
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        free = None
    if no_space(exc) or (free is not None and free < DISK_RESERVE):
        # an OSError, not yet a NoSpaceError: a surrounding mccb.output.atomic_path names the file it renames
        # the video to, not its temporary name
        return OSError(errno.ENOSPC, "No space left on device", str(path))
    return SimError(f"the video encoder (ffmpeg) could not write {path}: {str(exc).splitlines()[0]}")


#: A video write that fails with less than this many bytes free is a full disk.
DISK_RESERVE = 8 * 1024 * 1024


def check_mp4(path: str | os.PathLike) -> None:
    """Raise :class:`~sim.exceptions.SimError` unless ``path`` is a complete MP4 file.

    An MP4 (ISO base media file) is a sequence of boxes, each starting with its 32-bit size
    (1: a 64-bit size follows; 0: to the end of the file) and a 4-letter type. A complete one
    has boxes that tile the file exactly, among them ``ftyp`` (first), ``mdat`` (the frames)
    and ``moov`` (the index a player needs, which the encoder writes last: a video cut short by
    a full disk or a killed encoder has none, "moov atom not found").
    """
    path = Path(path)
    size = path.stat().st_size if path.is_file() else 0
    seen, offset = [], 0
    with open(path, "rb") if size else open(os.devnull, "rb") as fh:
        while offset < size:
            fh.seek(offset)
            head = fh.read(16)
            if len(head) < 8:
                break
            box, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if box == 1 and len(head) == 16:
                box = int.from_bytes(head[8:16], "big")
            elif box == 0:
                box = size - offset
            if box < 8 or offset + box > size:
                break
            seen.append(kind)
            offset += box
    missing = [k.decode() for k in (b"ftyp", b"mdat", b"moov") if k not in seen]
    if not size or offset != size or missing or seen[0] != b"ftyp":
        why = "it is empty" if not size else (f"it has no {', '.join(missing)} box" if missing else
                                              "its boxes do not tile the file")
        raise SimError(f"the video {path} is incomplete ({why}): the encoder did not finish it")
