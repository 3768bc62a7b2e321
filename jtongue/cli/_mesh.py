"""``jtongue mesh`` and ``jtongue demo``."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._errors import InputError


def _load_params(path: str | None):
    from ..model import ShapeParams

    if path is None:
        return ShapeParams.default()
    if not Path(path).is_file():
        raise InputError(f"params file {path} does not exist")
    return ShapeParams.from_json(Path(path))


def add_palate_option(p: argparse.ArgumentParser, what: str,
                      default: str = "the default palate") -> None:
    """The ``--palate PALATE.csv`` option: a speaker's own palate instead of the default."""
    p.add_argument("--palate", metavar="PALATE.csv",
                   help="the speaker's own palate, a traced midsagittal outline (CSV with "
                        f"x_mm,y_mm and optionally landmark columns), {what} (default: "
                        f"{default})")


def load_palate(path: str | None):
    """The palate of ``--palate`` (:func:`jtongue.geometry.read_palate_csv`), or the default."""
    from ..geometry import Palate, read_palate_csv

    return Palate.default() if path is None else read_palate_csv(path)


def _check_outputs(*paths: str | None) -> None:
    from ..tessellate import MESH_FORMATS

    for p in paths:
        if p is None:
            continue
        folder = Path(p).parent
        if not folder.is_dir():
            raise InputError(f"cannot write {p}: folder {folder} does not exist")
    mesh_path = paths[0]
    if mesh_path is not None:
        suffix = Path(mesh_path).suffix.lower().lstrip(".")
        if suffix not in MESH_FORMATS:
            raise InputError(
                f"cannot write {mesh_path}: unknown mesh format {Path(mesh_path).suffix!r}; "
                f"use one of {', '.join('.' + f for f in MESH_FORMATS)}"
            )


def cmd_mesh(args: argparse.Namespace) -> int:
    """Tessellate one parameter set and write the mesh (and optionally a picture)."""
    _check_outputs(args.out, args.png)
    params = _load_params(args.params)
    palate = load_palate(args.palate)  # read (and checked) before any work
    from ..tessellate import tessellate

    mesh = tessellate(params, method=args.method, spacing_mm=args.spacing)
    mesh.save(args.out)
    if args.png:
        from ..render import render_views

        render_views(params, mesh, args.png, palate)
    print(f"wrote {args.out}: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, "
          f"volume {mesh.volume / 1000:.2f} cm^3" + (f"; picture {args.png}" if args.png else ""))
    return 0


#: How to open what the demo writes, by suffix.
_OPEN_WITH = {
    ".obj": "a 3-D viewer (Blender: File > Import > Wavefront, MeshLab)",
    ".glb": "Blender (File > Import > glTF 2.0) or a three.js / glTF viewer",
    ".png": "an image viewer",
    ".mp4": "a video player (VLC, mpv) or a web browser",
    ".wav": "an audio player",
    ".json": "a text editor",
    ".tsv": "a text editor or a spreadsheet",
}


def _written(paths) -> list[str]:
    """One line per file or folder the demo wrote: path, size and how to open it."""
    lines = []
    for path in map(Path, paths):
        if path.is_dir():
            files = [f for f in path.iterdir() if f.is_file()]
            size = sum(f.stat().st_size for f in files)
            kinds = sorted({f.suffix.lower() for f in files})
            how = ", ".join(_OPEN_WITH.get(k, "") for k in kinds if k in _OPEN_WITH)
            lines.append(f"{path}/  ({len(files)} files, {size / 1e6:.1f} MB): {how}")
        elif path.is_file():
            size = path.stat().st_size
            lines.append(f"{path}  ({size / 1e3:.0f} kB): "
                         f"{_OPEN_WITH.get(path.suffix.lower(), 'a text editor')}")
    return lines


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job on the embedded defaults: the neutral tongue as mesh + picture, then a
    short sentence animated to an mp4 with per-frame meshes (presets are committed)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"cannot write the demo into {out}: {out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    from .._export import first_run_notice
    from ..geometry import Palate
    from ..model import ShapeParams
    from ..render import render_views
    from ..tessellate import tessellate

    # its programs are plain jitted functions of the whole package: keyed by its sources
    compiled = first_run_notice("the demo's programs", 20,
                                Path(__file__).resolve().parent.parent.rglob("*.py"))
    params = ShapeParams.default()
    palate = Palate.default()
    mesh = tessellate(params)
    mesh.save(out / "tongue.obj")
    params.to_json(out / "tongue_params.json")
    render_views(params, mesh, out / "tongue.png", palate, title="default tongue (schwa)")
    print(f"wrote {out / 'tongue.obj'} ({len(mesh.faces)} faces), {out / 'tongue.png'}, "
          f"{out / 'tongue_params.json'}")
    written = [out / "tongue.obj", out / "tongue.png", out / "tongue_params.json"]
    if not args.no_animation:
        from ..animation import demo as animate_demo

        written += animate_demo(out / "animation").paths.values()
        compiled()  # the mesh alone compiles only part of them
    print("The demo wrote (path, size, how to open it):")
    for line in _written(written):
        print("  " + line)
    return 0


def register(sub) -> None:
    p = sub.add_parser("mesh", help="tessellate a parameter set into a mesh file",
                       description="Tessellate shape parameters into OBJ/PLY/STL/GLB.")
    p.add_argument("--params", metavar="FILE.json", help="ShapeParams JSON (default: neutral)")
    p.add_argument("--out", required=True, help="mesh file: .obj, .ply, .stl or .glb")
    p.add_argument("--png", metavar="VIEW.png", help="also write a midsagittal + 3-D picture")
    p.add_argument("--method", default="marching_cubes", choices=["marching_cubes", "shrinkwrap"])
    p.add_argument("--spacing", type=float, default=1.0, metavar="MM",
                   help="marching-cubes grid spacing in mm (default 1)")
    add_palate_option(p, "drawn in the --png picture")
    p.set_defaults(func=cmd_mesh)
    d = sub.add_parser("demo", help="run the main job on the embedded defaults")
    d.add_argument("--out", default="out", help="output folder (default: out)")
    d.add_argument("--no-animation", action="store_true",
                   help="only the mesh and picture, no talking animation")
    d.set_defaults(func=cmd_demo)
