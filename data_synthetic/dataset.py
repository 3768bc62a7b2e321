"""The committed figure-4 dataset: clean and degraded images of the seven vowel outlines.

Layout (``jtongue synth --out DIR --seed N`` writes exactly this; the package ships the copy
built with seed 0 under ``data_synthetic/figure4``)::

    DIR/manifest.json              seed, image list
    DIR/clean/IY.png  IY.json      one image per vowel (black curve), ... UW
    DIR/clean/overlay.png/.json    the seven curves numbered 1-7, colours + line styles
    DIR/degraded/IY.jpg  IY.json   the same after seeded degradation (grey JPEG)
    DIR/degraded/overlay.jpg/.json (colour JPEG)

Each ``NAME.json`` sidecar sits beside its image and holds the calibration and the ground-truth
polylines (see :mod:`data_synthetic.calibration`, :mod:`data_synthetic.render`).
"""

from __future__ import annotations

import io
import json
import os
from importlib import resources
from pathlib import Path

import numpy as np

from jtongue import InputError
from jtongue._io import write_bytes_atomic, write_text_atomic

from .degrade import apply_raster, degrade_sidecar, random_degradation
from .outlines import VOWEL_ORDER
from .render import (
    CurveSpec,
    overlay_curves,
    overlay_numbers,
    render_image,
    vowel_curve,
    vowel_title,
)

#: Names of the images of a dataset, in order (the vowels, then the overlay).
IMAGE_NAMES: tuple[str, ...] = (*VOWEL_ORDER, "overlay")

#: Title of the overlay image.
OVERLAY_TITLE = "Tongue shape during vowel production (1 heed ... 7 food)"

#: Seed of the committed dataset.
DEFAULT_SEED = 0


def png_bytes(image: np.ndarray) -> bytes:
    """Encode an RGB uint8 image as PNG without metadata (byte-reproducible)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=9)
    return buf.getvalue()


def _curves(name: str, *, linewidth_px: float | None = None,
            gaps_mm: dict | None = None) -> list[CurveSpec]:
    gaps_mm = gaps_mm or {}
    if name == "overlay":
        kw = {} if linewidth_px is None else {"linewidth_px": linewidth_px}
        return overlay_curves(gaps_mm=gaps_mm, **kw)
    kw = {} if linewidth_px is None else {"linewidth_px": linewidth_px}
    return [vowel_curve(name, gaps_mm=gaps_mm.get(name, ()), **kw)]


def render_clean(name: str) -> tuple[np.ndarray, dict]:
    """The clean image and sidecar of one dataset entry (a vowel name or ``"overlay"``)."""
    if name not in IMAGE_NAMES:
        raise InputError(f"unknown figure-4 image {name!r}; valid: {list(IMAGE_NAMES)}")
    curves = _curves(name)
    if name == "overlay":
        return render_image(curves, texts=overlay_numbers(curves), title=OVERLAY_TITLE)
    return render_image(curves, title=vowel_title(name))


def render_degraded(name: str, seed: int) -> tuple[bytes, dict]:
    """The degraded JPEG bytes and sidecar of one entry, drawn from ``(seed, entry number)``."""
    if name not in IMAGE_NAMES:
        raise InputError(f"unknown figure-4 image {name!r}; valid: {list(IMAGE_NAMES)}")
    rng = np.random.default_rng([int(seed), IMAGE_NAMES.index(name)])
    base = _curves(name)
    deg = random_degradation(rng, base, overlay=name == "overlay")
    curves = _curves(name, linewidth_px=deg.linewidth_px, gaps_mm=deg.gaps_mm)
    texts = list(overlay_numbers(curves)) if name == "overlay" else []
    title = OVERLAY_TITLE if name == "overlay" else vowel_title(name)
    image, sidecar = render_image(curves, texts=[*texts, *deg.labels], title=title)
    jpeg, m = apply_raster(image, deg, rng)
    sidecar = degrade_sidecar(sidecar, m, deg)
    sidecar["texts"] = [t.text for t in texts] + [t.text for t in deg.labels]
    sidecar["seed"] = int(seed)
    return jpeg, sidecar


def _sidecar_text(sidecar: dict, image_name: str) -> str:
    return json.dumps({"image": image_name, **sidecar}, indent=1, ensure_ascii=False) + "\n"


def write_dataset(out_dir: str | os.PathLike, *, seed: int = DEFAULT_SEED,
                  names: tuple[str, ...] = IMAGE_NAMES) -> list[Path]:
    """Write the clean and degraded images with their sidecars (see the module docstring).

    Parameters
    ----------
    out_dir : path
        Target folder; created if missing (its parent must exist).
    seed : int
        Seed of the degradations (the clean images do not depend on it).
    names : tuple of str
        Subset of :data:`IMAGE_NAMES` to write.

    Returns
    -------
    list of Path
        Every file written (images and sidecars, then the manifest).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    unknown = [n for n in names if n not in IMAGE_NAMES]
    if unknown:
        raise InputError(f"unknown figure-4 image(s) {unknown}; valid: {list(IMAGE_NAMES)}")
    out = Path(out_dir)
    if not out.parent.is_dir():
        raise InputError(f"cannot write dataset to {out}: folder {out.parent} does not exist")
    if out.exists() and not out.is_dir():
        raise InputError(f"cannot write dataset to {out}: it is a file")
    (out / "clean").mkdir(parents=True, exist_ok=True)
    (out / "degraded").mkdir(parents=True, exist_ok=True)
    written = []
    for name in names:
        image, sidecar = render_clean(name)
        written += _write_pair(out / "clean", name, ".png", png_bytes(image), sidecar)
        jpeg, sidecar = render_degraded(name, int(seed))
        written += _write_pair(out / "degraded", name, ".jpg", jpeg, sidecar)
    manifest = {
        "format": "jtongue.figure4-dataset",
        "version": 1,
        "seed": int(seed),
        "images": [str(p.relative_to(out)) for p in written if p.suffix != ".json"],
    }
    write_text_atomic(out / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    return [*written, out / "manifest.json"]


def _write_pair(folder: Path, name: str, suffix: str, data: bytes, sidecar: dict) -> list[Path]:
    image_path = folder / f"{name}{suffix}"
    write_bytes_atomic(image_path, data)
    write_text_atomic(folder / f"{name}.json", _sidecar_text(sidecar, image_path.name))
    return [image_path, folder / f"{name}.json"]


def dataset_path(relative: str = "") -> Path:
    """Path of a file of the committed dataset, e.g. ``dataset_path("clean/IY.png")``."""
    root = Path(str(resources.files("data_synthetic").joinpath("figure4")))
    path = root / relative
    if not path.exists():
        raise InputError(f"{relative!r} is not part of the figure-4 dataset under {root} "
                         f"(regenerate it with `jtongue synth --out {root}`)")
    return path


def load_truth(image_path: str | os.PathLike, curve: int | None = None) -> np.ndarray:
    """Ground-truth polyline (mm, root -> tip) of an image from its sidecar.

    ``curve`` is the sidecar index (1-7 on the overlay); it may be left out when the image holds
    one curve.
    """
    side = Path(image_path).with_suffix(".json")
    try:
        doc = json.loads(side.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read the sidecar {side}: {exc}") from exc
    curves = doc.get("curves") or []
    if curve is None:
        if len(curves) != 1:
            raise InputError(f"{side} holds {len(curves)} curves; pass curve=K")
        return np.asarray(curves[0]["points_mm"], dtype=np.float64)
    for c in curves:
        if c.get("index") == curve:
            return np.asarray(c["points_mm"], dtype=np.float64)
    have = [c.get("index") for c in curves]
    raise InputError(f"{side}: no curve with index {curve}; have {have}")
