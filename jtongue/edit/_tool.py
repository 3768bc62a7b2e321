"""The interactive shape tool (paper §3.2): every shape parameter on its own slider.

The paper describes "a tool ... to modify interactively and independently each shape parameter
of the model".  This module has two layers:

* :class:`ShapeEditor` -- the editing session without any window: current
  :class:`~jtongue.ShapeParams`, the midsagittal section, presets, penetration avoidance and
  JSON files.  Any front end can drive it (the matplotlib tool below, an ipywidgets panel in a
  notebook, a script).
* :class:`ShapeTool` -- a matplotlib figure over an editor: one slider per field of
  :data:`jtongue.FIELDS` with the ranges of :data:`SLIDERS`, the live midsagittal section with
  the palate and teeth, a coarse 3-D surface, buttons for the presets, penetration avoidance,
  reset and save/load.  It also runs headless (Agg) and is then driven programmatically.

Speed: a slider move recomputes the section only (one fused field evaluation on a 0.5 mm grid
plus Newton steps, about 10-20 ms) and blits it: only the section, the moved slider and the
status panel are redrawn over a saved background.  The 3-D surface (marching cubes on a 2.5 mm
grid) and the whole figure are redrawn when the mouse button is released, or after a short
pause in a long drag (``benchmarks/bench_edit.py`` measures both; docs/shape_tool.md).
"""

from __future__ import annotations

import functools
import io
import os
import textwrap
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from .. import presets
from .._errors import InputError
from .._io import write_bytes_atomic
from ..geometry import Palate, avoid_penetration, sagittal_section
from ..model import FIELD_INFO, FIELDS, FieldInfo, ShapeParams, skeleton
from ..tessellate import tessellate

# --------------------------------------------------------------------------- slider table


@dataclass(frozen=True)
class SliderSpec:
    """Range of one shape parameter on its slider.

    Attributes
    ----------
    name : str
        Field of :class:`~jtongue.ShapeParams`.
    lo, hi : float
        Slider range in the field's own unit (mm, rad, potential*mm, potential).
    unit : str
        Unit shown on the slider (``"deg"`` for angles, which are stored in radians).
    scale : float
        Displayed value per unit of the stored value (``180 / pi`` for angles, else 1).
    group : str
        What the field is (:attr:`jtongue.model.FieldInfo.kind`: tip, median, lateral,
        coronal, thickness); the slider's colour.
    """

    name: str
    lo: float
    hi: float
    unit: str
    scale: float
    group: str

    @classmethod
    def of(cls, info: FieldInfo) -> SliderSpec:
        """The slider of one row of :data:`jtongue.model.FIELD_INFO` (range in stored units)."""
        scale = info.slider_scale
        lo, hi = info.slider
        return cls(info.name, lo / scale, hi / scale, info.slider_unit, scale, info.kind)

    def to_display(self, value: float) -> float:
        """Stored value -> slider value."""
        return float(value) * self.scale

    def from_display(self, value: float) -> float:
        """Slider value -> stored value."""
        return float(value) / self.scale

    @property
    def label(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.name}{unit}"

    @property
    def description(self) -> str:
        return FIELD_INFO[self.name].description


#: Slider range of every field, in :data:`jtongue.FIELDS` order, from
#: :data:`jtongue.model.FIELD_INFO`.  The ranges cover the vowel and consonant shapes with room
#: to spare (a preset or file outside a range widens that slider rather than being clipped);
#: lengths and the thickness fields stay positive.
SLIDERS: tuple[SliderSpec, ...] = tuple(SliderSpec.of(info) for info in FIELD_INFO.values())

#: The same table keyed by field name.
SLIDER_SPECS: dict[str, SliderSpec] = {s.name: s for s in SLIDERS}


@jax.jit
def _outside_virtual(palate: Palate, params: ShapeParams) -> jax.Array:
    """Per skeleton point: outside the virtual palate (one dispatch instead of a dozen)."""
    return ~palate.virtual().contains(skeleton(params), tol=1e-9)


# --------------------------------------------------------------------------- the session


class ShapeEditor:
    """An editing session of one tongue shape, without any window.

    Parameters
    ----------
    params : ShapeParams, optional
        Starting shape (default :meth:`ShapeParams.default`).
    palate : Palate, optional
        Palate and teeth drawn with the section and used by :meth:`avoid_penetration`
        (default :meth:`Palate.default`).
    section_spacing_mm : float
        Sampling grid of the section search, mm (see :func:`jtongue.sagittal_section`).

    Notes
    -----
    The section is computed lazily and cached until the parameters change.  When the surface
    does not cross the plane ``z = 0`` (the tongue moved sideways out of it) the section is
    empty and :attr:`section_error` says why; a change of parameters never raises for that.
    """

    def __init__(self, params: ShapeParams | None = None, *, palate: Palate | None = None,
                 section_spacing_mm: float = 0.5):
        self._params = (ShapeParams.default() if params is None else params).validate()
        self.palate = Palate.default() if palate is None else palate
        self.section_spacing_mm = float(section_spacing_mm)
        self._initial = self._params
        self._section: np.ndarray | None = None
        self._penetrating: np.ndarray | None = None
        self._section_error: str | None = None
        self._listeners: list[Callable[[ShapeParams], None]] = []

    # ------------------------------------------------------------------ state
    @property
    def params(self) -> ShapeParams:
        """The current shape parameters."""
        return self._params

    @property
    def values(self) -> dict[str, float]:
        """The current parameters as ``{field: float}`` in stored units (mm, rad)."""
        return self._params.to_dict()

    @property
    def section(self) -> np.ndarray:
        """Midsagittal section of the current shape, ``(N, 2)`` mm (empty if none)."""
        if self._section is None:
            try:
                self._section = sagittal_section(self._params, spacing_mm=self.section_spacing_mm)
                self._section_error = None
            except ValueError as exc:
                self._section = np.zeros((0, 2))
                self._section_error = str(exc)
        return self._section

    @property
    def section_error(self) -> str | None:
        """Why the section is empty, or ``None``."""
        _ = self.section
        return self._section_error

    @property
    def section_area_mm2(self) -> float:
        """Area enclosed by the section, mm^2 (0 when empty)."""
        s = self.section
        if len(s) < 3:
            return 0.0
        return float(0.5 * abs(np.sum(s[:, 0] * np.roll(s[:, 1], -1)
                                      - np.roll(s[:, 0], -1) * s[:, 1])))

    def skeleton_points(self) -> np.ndarray:
        """The ten skeleton points ``vl[0..9]``, ``(10, 3)`` mm."""
        return np.asarray(skeleton(self._params))

    def penetrating(self) -> np.ndarray:
        """Indices of the skeleton points outside the virtual palate (what pass 1 corrects)."""
        if self._penetrating is None:
            outside = np.asarray(_outside_virtual(self.palate, self._params))
            self._penetrating = np.flatnonzero(outside)
        return self._penetrating

    # ------------------------------------------------------------------ changes
    def on_change(self, callback: Callable[[ShapeParams], None]) -> None:
        """Call ``callback(params)`` after every change of the parameters."""
        self._listeners.append(callback)

    def set(self, name: str, value: float) -> ShapeParams:
        """Set one field (stored units: mm, rad); ``ValueError`` names a bad field or value."""
        return self.update({name: value})

    def update(self, values: Mapping[str, float]) -> ShapeParams:
        """Set several fields at once (stored units); the change is validated first."""
        clean: dict[str, float] = {}
        for name, value in values.items():
            if name not in SLIDER_SPECS:
                raise InputError(f"unknown shape parameter {name!r}; valid: {', '.join(FIELDS)}")
            try:
                clean[name] = float(value)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{name} must be a number, got {value!r}") from exc
        return self.set_params(self._params.replace(**clean))

    def set_params(self, params: ShapeParams) -> ShapeParams:
        """Replace the whole shape (validated)."""
        if not isinstance(params, ShapeParams):
            raise InputError(f"expected ShapeParams, got {type(params).__name__}")
        self._params = params.validate()
        self._section = None
        self._section_error = None
        self._penetrating = None
        for callback in self._listeners:
            callback(self._params)
        return self._params

    def reset(self) -> ShapeParams:
        """Back to the shape the session started with."""
        return self.set_params(self._initial)

    def apply_preset(self, name: str) -> ShapeParams:
        """Load a preset by name (:func:`jtongue.presets.names`; ``"neutral"`` is the default)."""
        if name.lower() == "neutral":
            return self.set_params(ShapeParams.default())
        try:
            params = presets.load(name)
        except ValueError as exc:
            raise InputError(f"{exc}, or neutral") from exc
        return self.set_params(params)

    def avoid_penetration(self) -> ShapeParams:
        """Apply pass 1 of penetration avoidance against :attr:`palate`.

        Raises
        ------
        ValueError
            When the tongue root lies outside the true palate: pass 1 never moves the root
            (the message says so; the shape stays as it was).
        """
        return self.set_params(avoid_penetration(self._params, self.palate))

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write the parameters as JSON (:meth:`ShapeParams.to_json`, atomic)."""
        path = Path(path)
        if not path.name or path.is_dir():
            raise InputError(f"cannot save to {str(path) or '(empty)'}: give a file name, "
                             "such as shape.json")
        self._params.to_json(path)
        return path

    def load(self, path: str | os.PathLike) -> ShapeParams:
        """Read parameters from a JSON file (:meth:`ShapeParams.from_json`)."""
        return self.set_params(ShapeParams.from_json(Path(path)))


# --------------------------------------------------------------------------- matplotlib tool

#: Seconds without a slider move after which the 3-D view is redrawn during a drag.
MESH_DELAY_S = 0.35
#: Grid spacing of the 3-D view's marching cubes, mm (coarse: the view is a preview).
MESH_SPACING_MM = 2.5


def is_interactive_backend(name: str | None = None) -> bool:
    """Whether matplotlib backend ``name`` (default: the current one) can open a window."""
    import matplotlib
    from matplotlib.backends import BackendFilter, backend_registry

    name = (name or matplotlib.get_backend()).lower()
    if name.startswith("module://"):
        return "inline" not in name  # notebook inline backends draw no window
    return name in backend_registry.list_builtin(BackendFilter.INTERACTIVE)


def _view_limits(palate: Palate) -> tuple[tuple[float, float], tuple[float, float], float]:
    """Fixed x / y limits (mm) of the sagittal view and half-width of the 3-D box."""
    if palate.kind == "outline":
        lo, hi = palate.view_box()
        x = (min(lo[0], -80.0) - 10.0, hi[0] + 12.0)
        y = (min(lo[1], -60.0) - 10.0, hi[1] + 8.0)
        return x, y, max(0.5 * (hi[0] - lo[0]), 40.0)
    c = np.asarray(palate.center)
    r = float(palate.radius)
    teeth = np.asarray(palate.teeth_origin)
    x = (min(c[0] - r, -80.0) - 10.0, max(c[0] + r, teeth[0]) + 12.0)
    y = (min(c[1] - r, -60.0) - 10.0, c[1] + r + 8.0)
    return x, y, max(r, 40.0)


def _view_centre(palate: Palate) -> np.ndarray:
    """Centre (mm) about which the 3-D box is placed: the sphere's, or for a traced palate the
    point as far below its top as the default dome's centre lies below its top."""
    if palate.kind == "sphere":
        return np.asarray(palate.center)
    lo, hi = palate.view_box()
    return np.array([0.5 * (lo[0] + hi[0]), hi[1] - 37.0, 0.0])


class ShapeTool:
    """A matplotlib window with a slider for every shape parameter (paper §3.2).

    Parameters
    ----------
    params : ShapeParams, optional
        Starting shape (default :meth:`ShapeParams.default`).
    palate : Palate, optional
        Palate and teeth (default :meth:`Palate.default`).
    headless : bool, optional
        Draw on an off-screen Agg canvas (no window, no pyplot state).  Default: headless
        unless the current matplotlib backend is interactive.
    params_path : path, optional
        Initial file name of the save/load box.
    mesh_spacing_mm : float
        Marching-cubes grid of the 3-D view, mm.
    figsize : (float, float)
        Figure size, inches.
    blit : bool, optional
        Redraw only what a slider move changes (the section, the skeleton, the slider handles
        and the status) over a saved background.  Default: on for windows whose backend
        supports it; headless tools draw the whole figure when asked (:meth:`draw`).

    Examples
    --------
    >>> tool = ShapeTool(headless=True)
    >>> tool.set("a2", math.radians(60))          # stored units: mm and rad
    >>> round(tool.sliders["a2"].val, 6)           # sliders show angles in degrees
    60.0
    >>> tool.save("shape.json"); tool.savefig("shape.png")
    """

    def __init__(self, params: ShapeParams | None = None, *, palate: Palate | None = None,
                 headless: bool | None = None, params_path: str | os.PathLike | None = None,
                 mesh_spacing_mm: float = MESH_SPACING_MM, figsize: tuple[float, float] = (15, 9),
                 blit: bool | None = None):
        self.editor = ShapeEditor(params, palate=palate)
        self.mesh_spacing_mm = float(mesh_spacing_mm)
        self.headless = (not is_interactive_backend()) if headless is None else bool(headless)
        #: Seconds of the last slider move (``section_s`` computing the section, ``draw_s``
        #: showing it, ``move_s`` both) and of the last 3-D update (``mesh_s``, ``mesh_draw_s``).
        self.timings: dict[str, float] = {}
        #: The last message shown in the status panel (errors included).
        self.message = ""
        self._mesh = None
        self._mesh_stale = True
        self._quiet = False
        self._dragged: str | None = None
        self._section_artists: list[Any] = []
        self._mesh_artist = None
        self._background = None
        self._need_full_draw = False
        self._make_figure(figsize, blit)
        self._make_views()
        self._make_sliders()
        self._make_buttons(params_path)
        self.editor.on_change(self._changed)
        self._redraw_section()
        self.refresh_3d()

    # ------------------------------------------------------------------ construction
    def _make_figure(self, figsize, blit: bool | None) -> None:
        if self.headless:
            from matplotlib.figure import Figure

            self.figure = Figure(figsize=figsize)
            _offscreen_canvas_class()(self.figure)
        else:
            import matplotlib.pyplot as plt

            self.figure = plt.figure(figsize=figsize)
            manager = self.figure.canvas.manager
            if manager is not None:
                manager.set_window_title("jtongue shape tool")
        self.canvas = self.figure.canvas
        if blit is None:
            blit = not self.headless and self.canvas.supports_blit
        self.blit = bool(blit)
        if self.blit:
            self.canvas.mpl_connect("draw_event", self._on_draw)
        self._timer = None
        if not self.headless:
            # The 3-D view follows on mouse release, or after a pause in a long drag.
            self._timer = self.canvas.new_timer(interval=int(MESH_DELAY_S * 1000))
            self._timer.single_shot = True
            self._timer.add_callback(self._refresh_if_stale)
            self.canvas.mpl_connect("button_release_event", lambda _e: self._refresh_if_stale())

    def _make_views(self) -> None:
        # jtongue.render (matplotlib's drawing code) is loaded by the window only: a
        # ShapeEditor without one never needs it.
        from ..render import PALATE_COLOR, draw_palate

        fig = self.figure
        pal = self.editor.palate
        self.ax_section = fig.add_axes((0.045, 0.30, 0.40, 0.64))
        draw_palate(self.ax_section, pal)
        xlim, ylim, half = _view_limits(pal)
        self.ax_section.set_xlim(*xlim)
        self.ax_section.set_ylim(*ylim)
        self.ax_section.set_autoscale_on(False)
        self.ax_section.set_title("midsagittal section (z = 0)")
        self._marks, = self.ax_section.plot([], [], "x", color="crimson", ms=9, mew=2,
                                            label="outside virtual palate", zorder=5,
                                            animated=self.blit)
        self.ax_3d = fig.add_axes((0.475, 0.40, 0.30, 0.56), projection="3d")
        c = _view_centre(pal)
        # A fixed cube (x, z, y centre and half-size): the camera does not jump between shapes.
        self._box = (c[0] - 0.2 * half, c[2], c[1] - 0.35 * half, 1.15 * half)
        xs, ys, zs = pal.wireframe()  # the dome, or a traced palate's vault
        self.ax_3d.plot_wireframe(xs, zs, ys, color=PALATE_COLOR, lw=0.3, alpha=0.5)
        self.ax_3d.view_init(elev=20, azim=-60)
        # The status lives in an axes, not on the figure, so that savefig draws it while it
        # is an animated (blitted) artist.
        ax_status = fig.add_axes((0.48, 0.04, 0.30, 0.33))
        ax_status.set_axis_off()
        self.status = ax_status.text(0.0, 1.0, "", fontsize=8.5, va="top", family="monospace",
                                     transform=ax_status.transAxes, animated=self.blit)

    def _make_sliders(self) -> None:
        from matplotlib.widgets import Slider

        self.sliders: dict[str, Slider] = {}
        top, bottom = 0.965, 0.035
        step = (top - bottom) / len(SLIDERS)
        values = self.editor.values
        for k, spec in enumerate(SLIDERS):
            ax = self.figure.add_axes((0.815, top - (k + 0.8) * step, 0.12, 0.6 * step))
            v = spec.to_display(values[spec.name])
            lo, hi = spec.to_display(spec.lo), spec.to_display(spec.hi)
            slider = Slider(ax, spec.label, min(lo, v), max(hi, v), valinit=v,
                            valfmt="%.3f" if spec.group == "thickness" else "%.1f",
                            color=_GROUP_COLORS[spec.group])
            slider.label.set_fontsize(8.5)
            slider.valtext.set_fontsize(8.5)
            slider.on_changed(self._slider_callback(spec))
            if self.blit:
                slider.drawon = False  # the tool blits; a slider would redraw everything
                for artist in (slider.poly, slider._handle, slider.valtext):
                    artist.set_animated(True)
            self.sliders[spec.name] = slider

    def _slider_callback(self, spec: SliderSpec) -> Callable[[float], None]:
        def moved(value: float) -> None:
            if self._quiet:
                return
            self._dragged = spec.name  # its bar moved already; _changed must redraw it
            try:
                self._run(lambda: self.editor.set(spec.name, spec.from_display(value)))
            finally:
                self._dragged = None

        return moved

    def _make_buttons(self, params_path) -> None:
        fig = self.figure
        self.buttons: dict[str, Any] = {}
        try:
            names = ["neutral", *presets.names()]
        except ValueError as exc:  # a broken preset file must not stop the tool
            names = ["neutral"]
            self.message = f"presets unavailable: {exc}"
        width = 0.42 / len(names)
        fig.text(0.05, 0.222, "presets", fontsize=8.5)
        for k, name in enumerate(names):
            ax = fig.add_axes((0.05 + k * width, 0.17, 0.92 * width, 0.045))
            self._add_button(ax, name, lambda name=name: self.apply_preset(name))
        actions = (("avoid penetration", self.avoid_penetration), ("reset", self.reset),
                   ("save", lambda: self.save(self.path_box.text)),
                   ("load", lambda: self.load(self.path_box.text)))
        for k, (name, action) in enumerate(actions):
            ax = fig.add_axes((0.05 + k * 0.105, 0.105, 0.097, 0.045))
            self._add_button(ax, name, action)
        default = "tongue_params.json" if params_path is None else str(params_path)
        # hovercolor = color: a plain TextBox redraws the whole figure when the mouse crosses it.
        self.path_box = _path_box_class()(fig.add_axes((0.09, 0.045, 0.38, 0.04)), "file ",
                                          initial=default, color="0.95", hovercolor="0.95")
        self.path_box.label.set_fontsize(8.5)

    def _add_button(self, ax, name: str, action: Callable[[], Any]) -> None:
        from matplotlib.widgets import Button

        button = Button(ax, name, color="0.92", hovercolor="0.82")
        button.label.set_fontsize(8.5)
        button.on_clicked(lambda _event: self._run(action))
        self.buttons[name] = button

    # ------------------------------------------------------------------ programmatic use
    @property
    def params(self) -> ShapeParams:
        """The current shape parameters."""
        return self.editor.params

    @property
    def section(self) -> np.ndarray:
        """The midsagittal section on display, ``(N, 2)`` mm."""
        return self.editor.section

    @property
    def mesh(self):
        """The 3-D view's :class:`~jtongue.Mesh` of the current shape (re-made if stale)."""
        self._refresh_if_stale()
        return self._mesh

    @property
    def mesh_is_stale(self) -> bool:
        """Whether the 3-D view still shows an older shape (it follows on mouse release)."""
        return self._mesh_stale

    def set(self, name: str, value: float) -> ShapeParams:
        """Set field ``name`` to ``value`` in stored units (mm, rad) and move its slider."""
        return self.editor.set(name, value)

    def update(self, values: Mapping[str, float]) -> ShapeParams:
        """Set several fields at once (stored units)."""
        return self.editor.update(values)

    def set_params(self, params: ShapeParams) -> ShapeParams:
        """Show a whole new shape."""
        return self._and_3d(self.editor.set_params(params))

    def apply_preset(self, name: str) -> ShapeParams:
        """Load preset ``name`` (a vowel of :func:`jtongue.presets.names` or ``"neutral"``)."""
        out = self.editor.apply_preset(name)
        self.show_message(f"preset {name}")
        return self._and_3d(out)

    def avoid_penetration(self) -> ShapeParams:
        """Apply penetration avoidance (pass 1) to the shape on display.

        Raises ``ValueError`` when the tongue root lies outside the true palate (see
        :meth:`ShapeEditor.avoid_penetration`); the button shows the message.
        """
        before = len(self.editor.penetrating())
        out = self.editor.avoid_penetration()
        after = len(self.editor.penetrating())
        self.show_message(f"penetration avoidance: {before} -> {after} skeleton points outside")
        return self._and_3d(out)

    def reset(self) -> ShapeParams:
        """Back to the starting shape."""
        out = self.editor.reset()
        self.show_message("reset")
        return self._and_3d(out)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the parameters as JSON (atomic); the file box shows ``path``."""
        out = self.editor.save(path)
        self._set_path(path)
        self.show_message(f"saved {out}")
        return out

    def load(self, path: str | os.PathLike) -> ShapeParams:
        """Read parameters from a JSON file and move every slider to them."""
        out = self.editor.load(path)
        self._set_path(path)
        self.show_message(f"loaded {path}")
        return self._and_3d(out)

    def refresh_3d(self) -> None:
        """Re-tessellate the current shape and redraw the 3-D view."""
        from ..render import draw_3d

        t0 = time.perf_counter()
        mesh = tessellate(self.editor.params, spacing_mm=self.mesh_spacing_mm)
        t1 = time.perf_counter()
        ax = self.ax_3d
        elev, azim = ax.elev, ax.azim  # keep the user's rotation
        if self._mesh_artist is not None:
            self._mesh_artist.remove()
        before = set(ax.collections)
        draw_3d(ax, mesh, None)
        self._mesh_artist = next(c for c in ax.collections if c not in before)
        x, z, y, half = self._box
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(z - half, z + half)
        ax.set_zlim(y - half, y + half)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(f"3-D ({self.mesh_spacing_mm:g} mm grid): {len(mesh.faces)} triangles, "
                     f"{mesh.volume / 1000:.1f} cm³", fontsize=9)
        self._mesh = mesh
        self._mesh_stale = False
        self.timings["mesh_s"] = t1 - t0
        self.timings["mesh_draw_s"] = time.perf_counter() - t1
        self._update_status()
        self._need_full_draw = True
        self._show()

    def savefig(self, path: str | os.PathLike, *, dpi: int = 100) -> Path:
        """Write the whole tool (3-D view up to date) as a PNG, atomically."""
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise InputError(f"cannot write {path}: the shape tool is saved as .png")
        self._refresh_if_stale()
        buf = io.BytesIO()
        self.figure.savefig(buf, format="png", dpi=dpi)
        write_bytes_atomic(path, buf.getvalue())
        return path

    def draw(self) -> None:
        """Render the whole figure now."""
        self.canvas.draw()

    def show(self) -> None:
        """Open the window and run the GUI loop until it is closed (interactive backends)."""
        if self.headless:
            raise InputError("this ShapeTool is headless; use savefig(), or construct it "
                             "under an interactive matplotlib backend")
        import matplotlib.pyplot as plt

        plt.show()

    def close(self) -> None:
        """Close the window (a headless figure is simply dropped)."""
        if self._timer is not None:
            self._timer.stop()
        if not self.headless:
            import matplotlib.pyplot as plt

            plt.close(self.figure)

    # ------------------------------------------------------------------ internals
    def _run(self, action: Callable[[], Any]) -> None:
        """Run a GUI action; a bad value or file is reported in the status panel."""
        try:
            action()
        except (ValueError, OSError) as exc:
            self.message = f"error: {exc}"
            self._update_status()
            self._show(self._sync_sliders())

    def _and_3d(self, params: ShapeParams) -> ShapeParams:
        """After a jump (preset, file, reset): the 3-D view follows at once."""
        self.refresh_3d()
        return params

    def _changed(self, _params: ShapeParams) -> None:
        t0 = time.perf_counter()
        moved = self._sync_sliders()
        if self._dragged is not None and self._dragged not in moved:
            moved += (self._dragged,)
        _ = self.editor.section
        t1 = time.perf_counter()
        self._redraw_section()
        self._mesh_stale = True
        if self._timer is not None:
            self._timer.stop()
            self._timer.start()
        # During a mouse drag the status panel (a few lines of text, as costly to draw as the
        # section) waits for the release, which redraws everything with the 3-D view.
        dragging = self._dragged is not None
        if not dragging:
            self._update_status()
        self._show(moved, status=not dragging)
        t2 = time.perf_counter()
        self.timings.update(section_s=t1 - t0, draw_s=t2 - t1, move_s=t2 - t0)

    def _sync_sliders(self) -> tuple[str, ...]:
        """Move every slider to the editor's values without firing its callback.

        Returns the names of the sliders that moved."""
        moved = []
        self._quiet = True
        try:
            for name, value in self.editor.values.items():
                slider = self.sliders[name]
                v = SLIDER_SPECS[name].to_display(value)
                if slider.val != v:
                    self._need_full_draw |= _widen(slider, v)
                    drawon, slider.drawon = slider.drawon, False
                    slider.set_val(v)
                    slider.drawon = drawon
                    moved.append(name)
        finally:
            self._quiet = False
        return tuple(moved)

    def _redraw_section(self) -> None:
        from ..render import draw_sagittal

        ax = self.ax_section
        for artist in self._section_artists:
            artist.remove()
        before = set(ax.get_children())
        section = self.editor.section
        if len(section):
            draw_sagittal(ax, self.editor.params, None, section=section)
        self._section_artists = [a for a in ax.get_children() if a not in before]
        for artist in self._section_artists:
            artist.set_animated(self.blit)
        if ax.get_legend() is None:
            ax.legend(loc="lower left", fontsize=7.5)
        P = self.editor.skeleton_points()
        bad = self.editor.penetrating()
        self._marks.set_data(P[bad, 0], P[bad, 1])

    def _update_status(self) -> None:
        ed = self.editor
        p = ed.params
        bad = ed.penetrating()
        ms = {k: f"{1000 * self.timings[k]:.0f}" if k in self.timings else "-"
              for k in ("move_s", "mesh_s")}
        lines = [
            f"surface offset rho/V0  {float(p.rho) / float(p.V0):6.2f} mm",
            f"section area          {ed.section_area_mm2 / 100:6.2f} cm²",
            "skeleton: " + ("inside the virtual palate" if len(bad) == 0 else
                            "outside the virtual palate at " + ", ".join(f"vl{i}" for i in bad)),
            f"update: slider move {ms['move_s']} ms, 3-D {ms['mesh_s']} ms"
            + ("  (3-D follows on release)" if self._mesh_stale else ""),
        ]
        if ed.section_error:
            lines.append(_wrap("no section: " + ed.section_error, 54))
        if self.message:
            lines.append(_wrap(self.message, 54))
        self.status.set_text("\n".join(lines))

    def show_message(self, message: str) -> None:
        """Show ``message`` in the status panel (errors of GUI actions go there too)."""
        self.message = message
        self._update_status()
        self._show()

    def _set_path(self, path) -> None:
        box = self.path_box
        if box.text != str(path):
            events, box.eventson = box.eventson, False
            box.set_val(str(path))
            box.eventson = events

    def _refresh_if_stale(self) -> None:
        if self._mesh_stale:
            self.refresh_3d()

    # ------------------------------------------------------------------ drawing
    def _show(self, sliders: tuple[str, ...] = (), *, status: bool = True) -> None:
        """Bring the screen up to date after a change of the section, ``status`` and ``sliders``.

        With blitting, only those regions are restored from the saved background, redrawn
        and blitted; otherwise the canvas is asked for a full redraw.
        """
        if self.headless and not self.blit:
            return  # off screen: drawn on demand (draw, savefig)
        if not self.blit or self._background is None or self._need_full_draw:
            if self.headless:
                self.canvas.draw()  # what a window would do at its next idle moment
            else:
                self.canvas.draw_idle()
            return
        parts = [(self.ax_section.bbox, [*self._section_artists, self._marks])]
        if status:
            parts.append((self.status.axes.bbox, [self.status]))
        for name in sliders:
            slider = self.sliders[name]
            parts.append((self._slider_row(slider), [slider.poly, slider._handle,
                                                     slider.valtext]))
        height = int(round(self.figure.bbox.height))
        for bbox, _ in parts:
            # restore_region takes buffer coordinates (origin at the top left), and xy is
            # where the saved region's own corner goes: the background covers the figure.
            x0, y0, x1, y1 = (int(round(v)) for v in bbox.extents)
            self.canvas.restore_region(self._background, bbox=(x0, height - y1, x1, height - y0),
                                       xy=(0, 0))
        for _, artists in parts:
            for artist in artists:
                self.figure.draw_artist(artist)
        for bbox, _ in parts:
            self.canvas.blit(bbox)

    def _slider_row(self, slider):
        """Display box of a slider's bar and value text (its label is static)."""
        from matplotlib.transforms import Bbox

        box = slider.ax.bbox
        fig = self.figure.bbox
        return Bbox.from_extents(box.x0 - 2, max(box.y0 - 3, fig.y0), fig.x1,
                                 min(box.y1 + 3, fig.y1))

    def _dynamic_artists(self) -> list[Any]:
        out = [*self._section_artists, self._marks, self.status]
        for slider in self.sliders.values():
            out += [slider.poly, slider._handle, slider.valtext]
        return out

    def _on_draw(self, _event) -> None:
        """After a full draw: keep the background and draw the animated artists over it."""
        if self.canvas.is_saving():
            return  # savefig draws animated artists itself, at its own resolution
        self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        self._need_full_draw = False
        for artist in self._dynamic_artists():
            self.figure.draw_artist(artist)


@functools.cache
def _offscreen_canvas_class():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    class OffscreenCanvas(FigureCanvasAgg):
        """Agg canvas that draws only when asked: there is no window to keep up to date.

        Widgets call ``draw_idle`` after every change (a slider 23 times at construction);
        on a plain Agg canvas each call is a full synchronous redraw.
        """

        def draw_idle(self, *args, **kwargs) -> None:
            pass

    return OffscreenCanvas


@functools.cache
def _path_box_class():
    from matplotlib.widgets import TextBox

    class PathBox(TextBox):
        """A TextBox that ignores clicks elsewhere unless it is being typed in.

        matplotlib's TextBox answers every click outside it with a full synchronous redraw
        (``stop_typing``), which would delay the start of every slider drag by a whole frame.
        """

        def _click(self, event):
            if not self.capturekeystrokes and not self.ax.contains(event)[0]:
                return
            super()._click(event)

    return PathBox


_GROUP_COLORS = {"tip": "#4c72b0", "median": "#a2384a", "lateral": "#55a868",
                 "coronal": "#8172b2", "thickness": "#c49a2c"}


def _widen(slider, value: float) -> bool:
    """Stretch a slider's range so that ``value`` is on it (instead of clipping it).

    Returns whether the range changed (the slider's axes then need a full redraw)."""
    lo, hi = slider.valmin, slider.valmax
    if lo <= value <= hi:
        return False
    pad = 0.05 * (hi - lo)
    if value < lo:
        slider.valmin = value - pad
    else:
        slider.valmax = value + pad
    slider.ax.set_xlim(slider.valmin, slider.valmax)
    slider.poly.set_x(slider.valmin)
    return True


def _wrap(text: str, width: int) -> str:
    return "\n".join(textwrap.wrap(text, width))


__all__ = ["SLIDERS", "SLIDER_SPECS", "ShapeEditor", "ShapeTool", "SliderSpec",
           "is_interactive_backend"]
