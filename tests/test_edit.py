"""The shape tool (paper §3.2), driven headless: sliders, section, buttons, files, CLI."""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import pytest
from matplotlib.backend_bases import MouseEvent

import jtongue
from jtongue import FIELDS, ShapeParams, presets
from jtongue.cli import main
from jtongue.edit import SLIDER_SPECS, SLIDERS, ShapeEditor, ShapeTool
from jtongue.geometry import avoid_penetration


@pytest.fixture
def tool():
    return ShapeTool(headless=True)


def click(tool: ShapeTool, ax, fx: float = 0.5, fy: float = 0.5) -> None:
    """Press and release mouse button 1 at a point of ``ax`` (axes fractions), as a window does."""
    bb = ax.bbox
    x, y = bb.x0 + fx * bb.width, bb.y0 + fy * bb.height
    for name in ("button_press_event", "button_release_event"):
        MouseEvent(name, tool.canvas, x, y, button=1)._process()


def test_every_field_has_a_slider_in_field_order(tool):
    assert tuple(tool.sliders) == FIELDS
    assert tuple(s.name for s in SLIDERS) == FIELDS
    for spec in SLIDERS:
        if spec.name.startswith("l") or spec.name in ("rho", "V0"):
            assert spec.lo > 0, spec.name  # a slider cannot produce an invalid shape
        default = getattr(ShapeParams.default(), spec.name)
        assert spec.lo <= float(default) <= spec.hi, spec.name
    assert SLIDER_SPECS["a2"].unit == "deg" and SLIDER_SPECS["l1"].unit == "mm"


def test_dragging_y0_slider_translates_section_by_the_same_mm(tool):
    before = tool.section.copy()
    y_before = float(tool.params.y0)
    slider = tool.sliders["y0"]
    click(tool, slider.ax, fx=0.75)
    expected = slider.valmin + 0.75 * (slider.valmax - slider.valmin)
    assert slider.val == pytest.approx(expected, abs=1e-9)
    assert float(tool.params.y0) == pytest.approx(expected, abs=1e-9)
    dy = expected - y_before
    assert abs(dy) > 5
    # The tip position moves the whole skeleton rigidly, so the section moves with it.
    assert tool.section.shape == before.shape
    np.testing.assert_allclose(tool.section, before + [0.0, dy], atol=1e-6)


def test_angle_sliders_show_degrees_and_store_radians(tool):
    tool.set("a2", math.radians(60.0))
    assert tool.sliders["a2"].val == pytest.approx(60.0, abs=1e-9)
    slider = tool.sliders["c5"]
    click(tool, slider.ax, fx=0.8)
    assert float(tool.params.c5) == pytest.approx(math.radians(slider.val), abs=1e-12)
    assert slider.val > 40  # 80 % of the -70 .. 70 degree range


def test_bending_changes_section_and_saved_json(tool, tmp_path):
    before = tool.section.copy()
    t0 = time.perf_counter()
    tool.set("a2", float(tool.params.a2) + math.radians(20.0))
    print(f"one slider move (section update): {1000 * (time.perf_counter() - t0):.1f} ms")
    after = tool.section
    np.testing.assert_allclose(after, jtongue.sagittal_section(tool.params), atol=1e-9)
    # A sharper bend at vl1 swings the 52 mm behind it (l2 + l3) by 20 degrees.
    assert np.linalg.norm(after.mean(0) - before.mean(0)) > 5.0
    path = tool.save(tmp_path / "shape.json")
    doc = json.loads(path.read_text())
    assert doc["params"]["a2"] == pytest.approx(float(tool.params.a2), abs=1e-15)
    assert doc["params"]["a2"] == pytest.approx(math.radians(tool.sliders["a2"].val), abs=1e-12)
    assert ShapeParams.from_json(path).to_dict() == tool.params.to_dict()
    assert tool.path_box.text == str(tmp_path / "shape.json")


def test_load_moves_every_slider_and_the_section(tool, tmp_path):
    values = {"x0": -12.0, "l2": 25.0, "l7": 18.5, "a1": 0.4, "c5": 0.2, "rho": 1.2}
    target = ShapeParams.from_dict(values)
    target.to_json(tmp_path / "in.json")
    tool.load(tmp_path / "in.json")
    for name, value in target.to_dict().items():
        assert tool.sliders[name].val == pytest.approx(SLIDER_SPECS[name].to_display(value))
    np.testing.assert_allclose(tool.section, jtongue.sagittal_section(target), atol=1e-9)
    assert not tool.mesh_is_stale  # a jump redraws the 3-D view at once


def test_preset_button_loads_the_preset_and_its_mesh(tool):
    name = presets.names()[0]
    click(tool, tool.buttons[name].ax)
    assert tool.params.to_dict() == presets.load(name).to_dict()
    assert not tool.mesh_is_stale
    expected = jtongue.tessellate(presets.load(name), spacing_mm=tool.mesh_spacing_mm)
    assert tool.mesh.volume == pytest.approx(expected.volume, rel=1e-9)
    click(tool, tool.buttons["neutral"].ax)
    assert tool.params.to_dict() == ShapeParams.default().to_dict()


def test_value_outside_slider_range_widens_the_slider(tool):
    tool.set("l3", 62.0)
    slider = tool.sliders["l3"]
    assert slider.valmax >= 62.0 and slider.val == pytest.approx(62.0)
    assert slider.ax.get_xlim()[1] == pytest.approx(slider.valmax)
    assert float(tool.params.l3) == 62.0


def test_invalid_value_raises_naming_the_field_and_keeps_the_shape(tool):
    before = tool.params.to_dict()
    with pytest.raises(ValueError, match="l1"):
        tool.set("l1", -3.0)
    with pytest.raises(ValueError, match="unknown shape parameter 'q'"):
        tool.set("q", 1.0)
    with pytest.raises(ValueError, match="rho must be a number"):
        tool.set("rho", "thick")
    assert tool.params.to_dict() == before
    assert tool.sliders["l1"].val == pytest.approx(before["l1"])


def test_load_button_reports_a_bad_file_and_keeps_the_shape(tool, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    before = tool.params.to_dict()
    tool.path_box.set_val(str(bad))
    click(tool, tool.buttons["load"].ax)
    assert tool.message.startswith("error:") and "bad.json" in tool.message
    assert "not valid JSON" in tool.message
    assert tool.params.to_dict() == before


def test_save_into_missing_folder_raises_and_writes_nothing(tool, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        tool.save(tmp_path / "nowhere" / "shape.json")
    assert not (tmp_path / "nowhere").exists()


def test_avoid_penetration_brings_the_skeleton_inside(tool):
    tool.set("y0", 9.0)  # the tip pushed up into the dome
    assert len(tool.editor.penetrating()) > 0
    expected = avoid_penetration(tool.params, tool.editor.palate)
    click(tool, tool.buttons["avoid penetration"].ax)
    assert tool.message.startswith("penetration avoidance:")
    assert len(tool.editor.penetrating()) == 0
    for name, value in tool.params.to_dict().items():  # sliders show the corrected shape
        assert tool.sliders[name].val == pytest.approx(SLIDER_SPECS[name].to_display(value))
    assert tool.params.to_dict() == expected.to_dict()


def test_avoid_penetration_reports_a_root_outside_the_palate_and_keeps_the_shape():
    # Pass 1 never moves the root vl3, so a root above the dome's rim cannot be corrected.
    tool = ShapeTool(headless=True)
    tool.set("a1", 1.5)  # the chain swings up: the root leaves the palate sphere
    assert tool.buttons["avoid penetration"].label.get_text() == "avoid penetration"
    before = tool.params.to_dict()
    click(tool, tool.buttons["avoid penetration"].ax)
    assert tool.message.startswith("error:") and "root vl3" in tool.message
    assert tool.params.to_dict() == before
    with pytest.raises(ValueError, match="outside the palate sphere"):
        tool.avoid_penetration()
    assert tool.params.to_dict() == before


def test_mesh_follows_the_shape_when_refreshed(tool):
    volume = tool.mesh.volume
    tool.set("l2", 28.0)
    assert tool.mesh_is_stale
    mesh = tool.mesh  # re-tessellated on demand (a window does it on mouse release)
    assert not tool.mesh_is_stale
    expected = jtongue.tessellate(tool.params, spacing_mm=2.5)
    assert mesh.volume == pytest.approx(expected.volume, rel=1e-9)
    assert mesh.volume > volume


def test_blitted_move_matches_a_full_redraw():
    tool = ShapeTool(headless=True, blit=True)
    tool.draw()
    tool.set("a2", math.radians(70.0))
    tool.set("x0", -20.0)
    click(tool, tool.sliders["l1"].ax, fx=0.3, fy=0.5)  # a drag ends in a full redraw
    tool.set("c4", 0.3)
    blitted = np.asarray(tool.canvas.buffer_rgba()).copy()
    tool.draw()
    full = np.asarray(tool.canvas.buffer_rgba())
    assert np.array_equal(blitted, full)


def test_savefig_writes_the_tool_as_png(tool, tmp_path):
    tool.set("a3", 0.7)
    path = tool.savefig(tmp_path / "tool.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1500, 900)
    assert not tool.mesh_is_stale
    with pytest.raises(ValueError, match=r"\.png"):
        tool.savefig(tmp_path / "tool.jpg")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tool.png"]


def test_editor_section_is_empty_when_the_tongue_leaves_the_midsagittal_plane():
    editor = ShapeEditor()
    seen = []
    editor.on_change(seen.append)
    editor.set("z0", 60.0)
    assert editor.section.shape == (0, 2)
    assert "does not cross" in editor.section_error
    assert editor.section_area_mm2 == 0.0
    editor.reset()
    assert editor.section_error is None and editor.section_area_mm2 > 1000
    assert len(seen) == 2


def test_cli_edit_without_display_exits_2_naming_the_fix(monkeypatch, capsys):
    if not sys.platform.startswith("linux"):
        pytest.skip("DISPLAY decides only on X11/Wayland systems")
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND"):
        monkeypatch.delenv(var, raising=False)
    assert main(["edit"]) == 2
    err = capsys.readouterr().err
    assert "no display available" in err and "--png" in err


def test_cli_edit_with_a_non_window_backend_exits_2(monkeypatch, capsys):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("MPLBACKEND", "agg")
    assert main(["edit"]) == 2
    assert "MPLBACKEND=agg cannot open a window" in capsys.readouterr().err


def test_cli_edit_png_renders_the_tool_headless(tmp_path, capsys):
    params = tmp_path / "p.json"
    ShapeParams.default().replace(a2=0.9).to_json(params)
    out = tmp_path / "tool.png"
    assert main(["edit", "--params", str(params), "--png", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert str(out) in capsys.readouterr().out


def test_cli_edit_bad_params_file_exits_2(tmp_path, capsys):
    assert main(["edit", "--params", str(tmp_path / "missing.json"),
                 "--png", str(tmp_path / "x.png")]) == 2
    assert "missing.json" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def _slider_rows() -> list[str]:
    """The slider table of docs/shape_tool.md, rendered from SLIDERS (one row per kind and
    unit)."""
    groups: dict[tuple[str, str], list] = {}
    for s in SLIDERS:
        groups.setdefault((s.group, s.unit), []).append(s)
    out = []
    for (kind, unit), specs in groups.items():
        names = " ".join(f"`{s.name}`" for s in specs)
        ranges = [f"{s.to_display(s.lo):.4g} … {s.to_display(s.hi):.4g}" for s in specs]
        shown = ranges[0] if len(set(ranges)) == 1 else ", ".join(ranges)
        out.append(f"| {kind} | {names} | {shown} | {unit or '—'} |")
    return out


def test_the_slider_table_of_the_docs_is_the_sliders():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "shape_tool.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines()
            if line.startswith("| ") and line.count("|") == 5 and "`" in line]
    assert rows == _slider_rows()
