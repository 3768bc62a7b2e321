"""Video frames of the talking tongue, and an atomic ffmpeg writer.

A frame has three panels and a caption:

* **midsagittal clipping view** (paper figure 5): palate dome, upper incisor, the tongue's
  section in the plane ``z = 0`` (after pass 2, so it never crosses the palate), the median
  skeleton, and a face profile whose lips and lower jaw follow the AUs;
* **3-D view**: the frame's mesh, flat-shaded and depth-sorted (painter's algorithm) in an
  orthographic camera, with the palate dome as a wire outline;
* **frontal view** (paper figure 7): lips from :func:`jtongue.animation.lip_shape`, upper and
  lower teeth, and the tongue seen through the opening;
* the phoneme caption: the current phoneme (IPA and ARPAbet) between its neighbours.

The panels are plain 2-D matplotlib artists updated in place every frame (no pyplot state,
no ``mplot3d``), which keeps a 960 x 540 frame at a few tens of milliseconds.
:class:`VideoWriter` feeds the frames to the ffmpeg binary of ``imageio-ffmpeg`` (H.264, AAC
sound), writing to a hidden temporary file that is renamed only when ffmpeg succeeded.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.artist import Artist, allow_rasterization
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch, Polygon, Rectangle
from matplotlib.path import Path as MplPath

from .._errors import InputError
from ..geometry import LATERAL_KNEE, Palate, lateral_drop
from ..model import skeleton
from ..render import PALATE_COLOR, TEETH_COLOR, TONGUE_EDGE, TONGUE_FACE
from ._lipsync import lip_outline, lip_shape

if TYPE_CHECKING:
    from ..speech import Timeline
    from ..tessellate import Mesh
    from ._frame import AnimationFrame

#: Video containers written (H.264 video, AAC sound).
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")
#: Default frame size, pixels.
DEFAULT_SIZE = (960, 540)
LIP_COLOR = "#c0505a"
LIP_EDGE = "#7d2a33"
SKIN_COLOR = "#f3d2bd"
SKIN_EDGE = "#b98b74"
MOUTH_COLOR = "#3b1416"
_TONGUE_RGB = np.array([0.91, 0.53, 0.56])
#: Sagittal view window, mm.
_SAGITTAL_LIMITS = ((-78.0, 42.0), (-60.0, 34.0))
#: Frontal view window (z, y), mm.
_FRONTAL_LIMITS = ((-36.0, 36.0), (-38.0, 22.0))
#: Jaw hinge (condyle) in the sagittal plane, mm; the lower jaw turns about it.
_CONDYLE = np.array([-80.0, 8.0])


@contextlib.contextmanager
def _quiet_fork():
    """Silence JAX's warning about ``os.fork`` while ffmpeg is started.

    :mod:`subprocess` forks and immediately executes ffmpeg, so the child never runs JAX
    code and the deadlock the warning is about cannot happen.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called",
                                category=RuntimeWarning)
        yield


def _umask_mode() -> int:
    """``0o666`` less the process umask: the mode a plainly created file would get."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def check_size(size: Any) -> tuple[int, int]:
    """``(width, height)`` in pixels, both even and at least 64 (H.264 4:2:0 needs even)."""
    if size is None:
        return DEFAULT_SIZE
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"video size must be (width, height) in pixels, got {size!r}") from None
    if w < 64 or h < 64 or w % 2 or h % 2:
        raise InputError(f"video size must be even numbers of pixels >= 64, got {w}x{h}")
    return w, h


# ---------------------------------------------------------------------- shaded projection
class OrthoCamera:
    """Orthographic view along ``-direction`` with the model's +y up on the screen.

    Parameters
    ----------
    azimuth_deg : float
        Camera position angle in the x-z plane from +x (anterior) towards +z (speaker's left).
    elevation_deg : float
        Camera height angle above the x-z plane.
    """

    def __init__(self, azimuth_deg: float, elevation_deg: float):
        az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
        c = np.array([np.cos(el) * np.cos(az), np.sin(el), np.cos(el) * np.sin(az)])
        up = np.array([0.0, 1.0, 0.0])
        right = np.cross(c, up)
        right /= np.linalg.norm(right)
        self.toward = c  # from the scene towards the camera
        self.right = right
        self.up = np.cross(right, c)
        light = c + 0.7 * self.up + 0.4 * right
        self.light = light / np.linalg.norm(light)

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) screen coordinates (mm) of (N, 3) points."""
        return np.column_stack([points @ self.right, points @ self.up])

    def shaded_faces(self, mesh: Mesh, keep: np.ndarray | None = None):
        """Visible faces, back to front: (F, 3, 2) screen triangles, (F, 3, 4) vertex RGBA.

        Faces turned away from the camera are dropped (the mesh is closed); the rest are
        sorted by depth and shaded per vertex (Lambert, for Gouraud interpolation).
        """
        visible = mesh.face_normals @ self.toward > 0.0
        if keep is not None:
            visible &= keep
        faces = mesh.faces[visible]
        depth = mesh.vertices[faces].mean(axis=1) @ self.toward
        faces = faces[np.argsort(depth)]
        shade = 0.38 + 0.62 * np.clip(mesh.vertex_normals @ self.light, 0.0, 1.0)
        rgba = np.ones((len(mesh.vertices), 4))
        rgba[:, :3] = np.clip(_TONGUE_RGB[None] * shade[:, None], 0.0, 1.0)
        screen = self.project(mesh.vertices)
        return screen[faces], rgba[faces]


class GouraudTriangles(Artist):
    """Triangles with per-vertex colours, drawn in the given order in one renderer call."""

    def __init__(self) -> None:
        super().__init__()
        self._verts = np.zeros((0, 3, 2))
        self._colors = np.zeros((0, 3, 4))

    def set_data(self, verts: np.ndarray, colors: np.ndarray) -> None:
        """(F, 3, 2) triangles in data coordinates and (F, 3, 4) RGBA per corner."""
        self._verts, self._colors = verts, colors
        self.stale = True

    @allow_rasterization
    def draw(self, renderer) -> None:
        if not self.get_visible() or len(self._verts) == 0:
            return
        gc = renderer.new_gc()
        self._set_gc_clip(gc)
        renderer.draw_gouraud_triangles(gc, self._verts, self._colors,
                                        self.axes.transData.frozen())
        gc.restore()
        self.stale = False


def mesh_section(mesh: Mesh, z: float = 0.0) -> list[np.ndarray]:
    """Closed polylines (x, y in mm) where the plane ``z`` cuts a closed mesh.

    The cut is trimesh's plane section (:meth:`trimesh.Trimesh.section`; a vertex within its
    merge tolerance of the plane counts as on it), its segments chained into loops; each loop
    is returned once around, without repeating its first point, and loops of fewer than three
    points are dropped.
    """
    path = mesh.to_trimesh().section(plane_origin=[0.0, 0.0, float(z)],
                                     plane_normal=[0.0, 0.0, 1.0])
    if path is None:
        return []
    loops = []
    for loop in path.discrete:
        pts = np.asarray(loop)[:, :2]
        if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
            pts = pts[:-1]  # trimesh closes a loop by repeating its start; the caller closes it
        if len(pts) >= 3:
            loops.append(pts)
    return loops


def _loops_path(loops: list[np.ndarray]) -> MplPath:
    if not loops:
        return MplPath(np.zeros((1, 2)), [MplPath.MOVETO])
    verts, codes = [], []
    for loop in loops:
        verts += [loop, loop[:1]]
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(loop) - 1) + [MplPath.CLOSEPOLY]
    return MplPath(np.concatenate(verts), codes)


# ---------------------------------------------------------------------- face profile
def smooth_closed(points: np.ndarray, per_segment: int = 8) -> np.ndarray:
    """Closed Catmull-Rom curve through the corners of a polygon (display smoothing)."""
    p = np.asarray(points, dtype=float)
    p0, p1, p2, p3 = np.roll(p, 1, 0), p, np.roll(p, -1, 0), np.roll(p, -2, 0)
    t = np.linspace(0.0, 1.0, per_segment, endpoint=False)[None, :, None]
    curve = 0.5 * (2 * p1[:, None] + (p2 - p0)[:, None] * t
                   + (2 * p0 - 5 * p1 + 4 * p2 - p3)[:, None] * t**2
                   + (3 * p1 - p0 - 3 * p2 + p3)[:, None] * t**3)
    return curve.reshape(-1, 2)


def _rotate(points: np.ndarray, angle: float, about: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    rel = points - about
    return about + rel @ np.array([[c, s], [-s, c]])  # clockwise: the jaw opens downwards


def sagittal_face(aus: dict[int, float]) -> dict[str, np.ndarray]:
    """Sagittal polylines (x, y in mm) of the face profile, lips and lower incisor.

    The upper face is fixed; the lower incisor and the chin turn about the condyle by the
    jaw drop of :func:`jtongue.animation.lip_shape`; the lips follow its opening and
    protrusion.  Display geometry only.
    """
    shape = lip_shape(aus)
    jaw = shape.jaw_drop / np.linalg.norm(np.array([-2.0, 1.0]) - _CONDYLE)
    pr, tuck = shape.protrusion, 4.0 * shape.labiodental
    uy, ly = shape.upper_y, shape.lower_y
    upper_lip = np.array([
        [2.5, 12.0], [11.0, 17.0], [12.5 + 0.9 * pr, 8.0], [11.5 + pr, uy + 2.5],
        [7.0 + 0.8 * pr, uy + 0.3], [3.5 + 0.4 * pr, uy], [2.0, min(uy + 2.0, 10.0)]])
    lower_lip = np.array([
        [1.0 - tuck, ly - 3.0], [3.5 + 0.4 * pr - tuck, ly], [7.0 + 0.8 * pr - tuck, ly - 0.3],
        [11.0 + pr - tuck, ly - 3.0], [11.5 + 0.8 * pr - 0.5 * tuck, ly - 7.0],
        [8.5, ly - 12.0], [1.0, ly - 12.0]])
    # The mandible (chin, lower incisor) turns about the condyle; the skin line runs from the
    # lower lip's labiomental fold over the chin to the throat.
    chin = _rotate(np.array([[12.0, -22.5], [8.0, -34.0], [-10.0, -42.0], [-32.0, -50.0]]),
                   jaw, _CONDYLE)
    chin = np.vstack([lower_lip[5], chin, [[-48.0, -62.0], [-60.0, -95.0]]])
    incisor = _rotate(np.array([[-2.5, 1.5], [0.5, -2.0], [-0.5, -12.0], [-6.0, -12.0],
                                [-5.5, -2.0]]), jaw, _CONDYLE)
    nose = np.array([[11.0, 17.0], [18.0, 19.0], [26.0, 24.0], [25.0, 28.5], [20.0, 40.0],
                     [16.0, 60.0]])
    return {"upper_lip": upper_lip, "lower_lip": lower_lip, "chin": chin,
            "lower_incisor": incisor, "nose": nose}


def _teeth_front(width: float = 22.0) -> list[tuple[float, float]]:
    """(z centre, half width) of the visible upper and lower teeth in the frontal view, mm."""
    widths = [8.5, 6.5, 7.5, 7.0]
    out, z = [], 0.0
    for w in widths:
        if z >= width + 8:
            break
        out += [(z + w / 2, w / 2), (-(z + w / 2), w / 2)]
        z += w
    return out


# ---------------------------------------------------------------------- the renderer
class FrameRenderer:
    """Draws frames of one animation into RGB arrays.

    Parameters
    ----------
    palate : Palate
    timeline : Timeline
        For the phoneme caption.
    size : (width, height), pixels
    title : str, optional
        Shown at the top (e.g. the text spoken).
    dpi : float
        Text size scales with it; 100 suits 960 x 540.
    extent : (2, 3) array, mm, optional
        Box the tongue stays in over the animation (:meth:`Animation.extent`); the views are
        fitted to it and the palate once, so they do not move between frames.
    """

    def __init__(self, palate: Palate, timeline: Timeline, *,
                 size: tuple[int, int] = DEFAULT_SIZE, title: str | None = None,
                 dpi: float | None = None, extent: Any = None):
        self.size = check_size(size)
        box = np.array([[-68.0, -50.0, -28.0], [8.0, 22.0, 28.0]])  # palate and a rest tongue
        if extent is not None:
            e = np.asarray(extent, dtype=float).reshape(2, 3)
            box = np.stack([np.minimum(box[0], e[0]), np.maximum(box[1], e[1])])
        if palate.kind == "outline":  # a traced palate may reach beyond the default frame
            lo, hi = palate.view_box()
            box = np.stack([np.minimum(box[0], lo), np.maximum(box[1], hi)])
        self._box = box
        w, h = self.size
        self.dpi = dpi if dpi is not None else 100.0 * h / 540.0
        self.palate = palate
        self.timeline = timeline
        self.fig = Figure(figsize=(w / self.dpi, h / self.dpi), dpi=self.dpi,
                          facecolor="white")
        self.canvas = FigureCanvasAgg(self.fig)
        self._camera = OrthoCamera(azimuth_deg=52.0, elevation_deg=24.0)
        self._front = OrthoCamera(azimuth_deg=0.0, elevation_deg=0.0)
        self._build_sagittal()
        self._build_3d()
        self._build_frontal()
        self._build_caption(title)
        #: The panels' axes, for callers that want to crop or annotate them.
        self.panels = {"sagittal": self._sag_ax, "3d": self._ax3d, "frontal": self._front_ax}
        self._dynamic = self._dynamic_artists()
        self._background = None

    # -- layout -------------------------------------------------------------------
    def _axes(self, rect, limits) -> Any:
        ax = self.fig.add_axes(rect)
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_color("0.8")
        return ax

    def _build_sagittal(self) -> None:
        (x0, x1), (y0, y1) = _SAGITTAL_LIMITS
        limits = ((min(x0, self._box[0, 0] - 3.0), x1), (min(y0, self._box[0, 1] - 3.0), y1))
        ax = self._axes([0.01, 0.12, 0.52, 0.80], limits)
        ax.set_title("midsagittal section", fontsize=9)
        out = self.palate.sagittal_outline()
        ax.plot(*out["dome"].T, color=PALATE_COLOR, lw=2.0, zorder=3)
        if len(out["teeth"]):  # a traced palate may stop short of the incisor
            ax.fill(*out["teeth"].T, facecolor=TEETH_COLOR, edgecolor=PALATE_COLOR, lw=1.0,
                    zorder=4)
        self._tongue_sec = PathPatch(_loops_path([]), facecolor=TONGUE_FACE,
                                     edgecolor=TONGUE_EDGE, lw=1.3, zorder=2)
        ax.add_patch(self._tongue_sec)
        (self._skel,) = ax.plot([], [], "o-", color="k", ms=3, lw=1.0, zorder=5)
        self._upper_lip = Polygon(np.zeros((3, 2)), closed=True, facecolor=LIP_COLOR,
                                  edgecolor=LIP_EDGE, lw=0.8, zorder=6)
        self._lower_lip = Polygon(np.zeros((3, 2)), closed=True, facecolor=LIP_COLOR,
                                  edgecolor=LIP_EDGE, lw=0.8, zorder=6)
        self._incisor = Polygon(np.zeros((3, 2)), closed=True, facecolor=TEETH_COLOR,
                                edgecolor=PALATE_COLOR, lw=1.0, zorder=4)
        for patch in (self._upper_lip, self._lower_lip, self._incisor):
            ax.add_patch(patch)
        (self._chin,) = ax.plot([], [], color=SKIN_EDGE, lw=1.6, zorder=6)
        (self._nose,) = ax.plot([], [], color=SKIN_EDGE, lw=1.6, zorder=6)
        self._time = ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=8, va="top",
                             color="0.3")
        self._sag_ax = ax

    def _build_3d(self) -> None:
        b = self._box
        box = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
        scr = self._camera.project(box)
        pad = 0.0
        limits = ((scr[:, 0].min() - pad, scr[:, 0].max() + pad),
                  (scr[:, 1].min() - pad, scr[:, 1].max() + pad))
        ax = self._axes([0.55, 0.45, 0.44, 0.48], limits)
        ax.set_title("3-D surface", fontsize=9)
        self._surf = GouraudTriangles()
        self._surf.set_zorder(2)
        ax.add_artist(self._surf)
        for line, alpha in self._palate_lines():
            ax.plot(*self._camera.project(line).T, color=PALATE_COLOR, lw=0.7, alpha=alpha,
                    zorder=3)
        self._info = ax.text(0.02, 0.04, "", transform=ax.transAxes, fontsize=7, color="0.35")
        self._ax3d = ax

    def _palate_lines(self) -> list[tuple[np.ndarray, float]]:
        """3-D polylines (mm) that sketch the palate in the 3-D panel, with their alpha."""
        pal = self.palate
        if pal.kind == "outline":
            # The midsagittal outline and the vault's coronal arcs at the landmarks.
            out = pal.sagittal_outline()["dome"]
            lines = [(np.column_stack([out, np.zeros(len(out))]), 0.5)]
            R = float(pal.lateral_radius)
            z = np.linspace(-LATERAL_KNEE * R, LATERAL_KNEE * R, 31)
            d = np.asarray(lateral_drop(z, R))
            for name in ("alveolar", "palatal", "velar"):
                p, n = pal.landmarks[name], pal.landmark_normal(name)
                lines.append((np.column_stack([p[0] + d * n[0], p[1] + d * n[1], z]), 0.5))
            return lines
        c, r = np.asarray(pal.center), float(pal.radius)
        a = np.linspace(0.0, np.pi, 40)
        # The dome's outline: its midsagittal arc and its rim.
        rim = np.linspace(0.0, 2.0 * np.pi, 80)
        o, u = np.asarray(pal.teeth_origin), np.asarray(pal.teeth_up)
        hw, th = float(pal.teeth_half_width), float(pal.teeth_height)
        return [(np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a),
                                  np.zeros_like(a)]), 0.5),
                (np.column_stack([c[0] + r * np.cos(rim), np.full_like(rim, c[1]),
                                  c[2] + r * np.sin(rim)]), 0.5),
                (np.array([o + [0, 0, -hw], o + [0, 0, hw], o + th * u + [0, 0, hw],
                           o + th * u + [0, 0, -hw], o + [0, 0, -hw]]), 0.55)]

    def _build_frontal(self) -> None:
        ax = self._axes([0.58, 0.03, 0.38, 0.37], _FRONTAL_LIMITS)
        ax.set_title("frontal view (lips)", fontsize=9)
        ax.set_facecolor(SKIN_COLOR)
        self._opening = Polygon(np.zeros((3, 2)), closed=True, facecolor=MOUTH_COLOR,
                                edgecolor="none", zorder=1)
        ax.add_patch(self._opening)
        self._front_tongue = GouraudTriangles()
        self._front_tongue.set_zorder(2)
        ax.add_artist(self._front_tongue)
        self._front_tongue.set_clip_path(self._opening)
        self._upper_teeth, self._lower_teeth = [], []
        for zc, hw in _teeth_front():
            for group, y0 in ((self._lower_teeth, -8.0), (self._upper_teeth, 0.0)):
                shade = 0.93 - 0.03 * abs(zc) / 8.0
                rect = Rectangle((zc - hw + 0.3, y0), 2 * hw - 0.6, 9.0,
                                 facecolor=(shade, shade, shade * 0.95),
                                 edgecolor="0.7", lw=0.4, zorder=3 if y0 < 0 else 4)
                ax.add_patch(rect)
                rect.set_clip_path(self._opening)
                group.append(rect)
        self._front_upper = Polygon(np.zeros((3, 2)), closed=True, facecolor=LIP_COLOR,
                                    edgecolor=LIP_EDGE, lw=0.8, zorder=6)
        self._front_lower = Polygon(np.zeros((3, 2)), closed=True, facecolor=LIP_COLOR,
                                    edgecolor=LIP_EDGE, lw=0.8, zorder=6)
        ax.add_patch(self._front_upper)
        ax.add_patch(self._front_lower)
        self._au_text = ax.text(0.02, 0.03, "", transform=ax.transAxes, fontsize=6.5,
                                color="0.3")
        self._front_ax = ax

    def _build_caption(self, title: str | None) -> None:
        if title:
            self.fig.text(0.5, 0.975, title, ha="center", va="top", fontsize=12)
        kw = {"va": "center", "transform": self.fig.transFigure}
        centre = 0.27
        self._cap_now = self.fig.text(centre, 0.06, "", ha="center", fontsize=16,
                                      color="#a2384a", weight="bold", **kw)
        self._cap_left = self.fig.text(centre - 0.07, 0.06, "", ha="right", fontsize=11,
                                       color="0.5", **kw)
        self._cap_right = self.fig.text(centre + 0.07, 0.06, "", ha="left", fontsize=11,
                                        color="0.5", **kw)

    def _dynamic_artists(self) -> list[Artist]:
        """Everything drawn inside the panels, plus the caption, in drawing order.

        Frames are blitted: the axes frames, titles and backgrounds are drawn once, the rest
        every frame (static lines over the tongue, such as the palate, are redrawn too so
        that they stay on top).
        """
        out: list[Artist] = []
        for ax in (self._sag_ax, self._ax3d, self._front_ax):
            fixed = {id(ax.patch), id(ax.title), id(ax._left_title), id(ax._right_title),
                     id(ax.xaxis), id(ax.yaxis), *(id(sp) for sp in ax.spines.values())}
            kids = [a for a in ax.get_children() if id(a) not in fixed]
            out += sorted(kids, key=lambda a: a.get_zorder())
        out += [self._cap_left, self._cap_now, self._cap_right]
        for a in out:
            a.set_animated(True)
        return out

    # -- per frame ------------------------------------------------------------------
    def _caption(self, segment: int) -> tuple[str, str, str]:
        def label(k: int) -> str:
            s = self.timeline[k]
            return "‖" if s.is_pause else s.ipa

        n = len(self.timeline)
        left = " ".join(label(k) for k in range(max(0, segment - 3), segment))
        right = " ".join(label(k) for k in range(segment + 1, min(n, segment + 4)))
        seg = self.timeline[segment]
        now = "pause" if seg.is_pause else f"/{seg.ipa}/ {seg.phoneme}"
        return left, now, right

    def _update_sagittal(self, frame: AnimationFrame) -> None:
        # The section of the frame's mesh itself: after pass 2, so it stays in the palate.
        self._tongue_sec.set_path(_loops_path(mesh_section(frame.mesh)))
        P = np.asarray(skeleton(frame.params))
        self._skel.set_data(P[:4, 0], P[:4, 1])
        face = sagittal_face(frame.aus)
        self._upper_lip.set_xy(smooth_closed(face["upper_lip"]))
        self._lower_lip.set_xy(smooth_closed(face["lower_lip"]))
        self._incisor.set_xy(face["lower_incisor"])
        self._chin.set_data(*face["chin"].T)
        self._nose.set_data(*face["nose"].T)
        self._time.set_text(f"t = {frame.time:5.2f} s   frame {frame.index}")

    def _update_3d(self, frame: AnimationFrame) -> None:
        tri, rgba = self._camera.shaded_faces(frame.mesh)
        self._surf.set_data(tri, rgba)
        moved = "pass 1 corrected" if frame.pass1_moved else ""
        proj = f"{frame.projected_vertices} vertices on the palate" \
            if frame.projected_vertices else ""
        self._info.set_text("   ".join(s for s in (f"{len(frame.mesh.faces)} triangles",
                                                    moved, proj) if s))

    def _update_frontal(self, frame: AnimationFrame) -> None:
        shape = lip_shape(frame.aus)
        out = lip_outline(shape)
        self._opening.set_xy(out["opening"])
        self._front_upper.set_xy(out["upper"])
        self._front_lower.set_xy(out["lower"])
        lower_edge = 1.0 - shape.jaw_drop  # lower incisal edge, behind the upper at rest
        for rect in self._lower_teeth:
            rect.set_y(lower_edge - 9.0)
        if shape.opening > 0.2:
            v = frame.mesh.vertices
            f = frame.mesh.faces
            near = (np.abs(v[:, 2]) <= shape.inner_half_width + 2.0) & \
                (v[:, 1] <= shape.upper_y + 2.0) & (v[:, 1] >= shape.lower_y - 2.0)
            tri, rgba = self._front.shaded_faces(frame.mesh, keep=near[f].any(axis=1))
            self._front_tongue.set_data(tri, rgba)
        else:
            self._front_tongue.set_data(np.zeros((0, 3, 2)), np.zeros((0, 3, 4)))
        a = frame.aus
        self._au_text.set_text(f"AU25 {a.get(25, 0):.2f}  AU26 {a.get(26, 0):.2f}  "
                               f"AU18 {a.get(18, 0):.2f}  AU20 {a.get(20, 0):.2f}")

    def render(self, frame: AnimationFrame) -> np.ndarray:
        """The frame as a (height, width, 3) uint8 RGB array."""
        self._update_sagittal(frame)
        self._update_3d(frame)
        self._update_frontal(frame)
        left, now, right = self._caption(frame.segment)
        self._cap_left.set_text(left)
        self._cap_now.set_text(now)
        self._cap_right.set_text(right)
        if self._background is None:
            self.canvas.draw()  # the static parts; animated artists are skipped
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        else:
            self.canvas.restore_region(self._background)
        renderer = self.canvas.get_renderer()
        for a in self._dynamic:
            a.draw(renderer)
        rgba = np.asarray(self.canvas.buffer_rgba())
        w, h = self.size
        img = np.zeros((h, w, 3), dtype=np.uint8)
        hh, ww = min(h, rgba.shape[0]), min(w, rgba.shape[1])
        img[:hh, :ww] = rgba[:hh, :ww, :3]
        return img

    def panel_box(self, name: str) -> tuple[slice, slice]:
        """Row and column slices of panel ``name`` in the rendered image."""
        box = self.panels[name].get_window_extent()
        h = self.size[1]
        return (slice(int(np.ceil(h - box.y1)), int(h - box.y0)),
                slice(int(np.ceil(box.x0)), int(box.x1)))

    def save_png(self, frame: AnimationFrame, path: str | os.PathLike) -> Path:
        """Render ``frame`` and write it as a PNG, atomically."""
        from .._io import write_bytes_atomic

        path = Path(path)
        if path.suffix.lower() != ".png":
            raise InputError(f"cannot write {path}: still frames are written as .png")
        import imageio.v3 as iio

        image = self.render(frame)
        write_bytes_atomic(path, iio.imwrite("<bytes>", image, extension=".png"))
        return path

    def close(self) -> None:
        self.fig.clear()


# ---------------------------------------------------------------------- the writer
class VideoWriter:
    """Frames -> H.264 video (and AAC sound) through ffmpeg, via a temporary file.

    Parameters
    ----------
    path : path
        ``.mp4``, ``.mkv`` or ``.mov``.
    fps : float
    size : (width, height), pixels (even)
    audio_wav : bytes, optional
        A WAV file to mux in (as AAC); the video keeps all its frames.
    quality : float
        imageio-ffmpeg quality 0..10 (6 = H.264 CRF 20).

    The video is written to a hidden file next to ``path`` and renamed by :meth:`close`;
    :meth:`abort` (or leaving a ``with`` block by an exception) removes it.
    """

    def __init__(self, path: str | os.PathLike, *, fps: float, size: tuple[int, int],
                 audio_wav: bytes | None = None, quality: float = 6.0):
        import imageio_ffmpeg

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in VIDEO_SUFFIXES:
            raise InputError(f"cannot write video {self.path}: unknown format {suffix!r}; use "
                             f"{' or '.join(VIDEO_SUFFIXES)}")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"cannot write video {self.path}: folder {folder} does not exist")
        self.size = check_size(size)
        self.fps = float(fps)
        self.n_frames = 0
        self._tmp_audio: str | None = None
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=suffix,
                                         dir=folder)
        os.close(fd)
        output = ["-movflags", "+faststart"] if suffix in (".mp4", ".mov") else []
        audio_args: dict[str, Any] = {}
        if audio_wav:
            fd, self._tmp_audio = tempfile.mkstemp(prefix=f".{self.path.name}.",
                                                   suffix=".wav", dir=folder)
            with os.fdopen(fd, "wb") as fh:
                fh.write(audio_wav)
            audio_args = {"audio_path": self._tmp_audio, "audio_codec": "aac"}
        self.has_audio = bool(audio_wav)
        self._gen = imageio_ffmpeg.write_frames(
            self._tmp, self.size, fps=self.fps, codec="libx264", quality=quality,
            macro_block_size=2, ffmpeg_log_level="error", output_params=output, **audio_args)
        try:
            with _quiet_fork():
                self._gen.send(None)
        except BaseException:
            self.abort()
            raise

    def append(self, image: np.ndarray) -> None:
        """Add one (height, width, 3) uint8 frame."""
        w, h = self.size
        if image.shape != (h, w, 3) or image.dtype != np.uint8:
            raise InputError(f"video frame must be a ({h}, {w}, 3) uint8 array, got "
                             f"{image.shape} {image.dtype}")
        self._gen.send(np.ascontiguousarray(image))
        self.n_frames += 1

    def close(self) -> Path:
        """Finish the file and move it to :attr:`path`."""
        if self.n_frames == 0:
            self.abort()
            raise InputError(f"cannot write video {self.path}: no frames")
        try:
            self._gen.close()
            os.chmod(self._tmp, _umask_mode())  # mkstemp made it private
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._cleanup_audio()
        return self.path

    def abort(self) -> None:
        """Stop ffmpeg and remove the temporary files."""
        try:
            self._gen.close()
        except Exception:  # noqa: BLE001 - ffmpeg may already have failed; we clean up anyway
            pass
        for p in (self._tmp,):
            try:
                os.unlink(p)
            except OSError:
                pass
        self._cleanup_audio()

    def _cleanup_audio(self) -> None:
        if self._tmp_audio is not None:
            try:
                os.unlink(self._tmp_audio)
            except OSError:
                pass
            self._tmp_audio = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def probe_video(path: str | os.PathLike) -> dict[str, Any]:
    """Frame count, duration (s) and stream kinds of a video, read back with ffmpeg.

    Returns ``{"frames": int, "seconds": float, "video": bool, "audio": bool}``; the frame
    count and duration are those of the decoded video stream.
    """
    import re
    import subprocess

    import imageio_ffmpeg

    path = Path(path)
    if not path.is_file():
        raise InputError(f"video {path} does not exist")
    with _quiet_fork():
        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
        proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i",
                               str(path)], capture_output=True, text=True, check=False)
    streams = re.findall(r"Stream #\d+:\d+.*?: (Video|Audio):", proc.stderr)
    return {"frames": int(frames), "seconds": float(seconds), "video": "Video" in streams,
            "audio": "Audio" in streams}
