"""Building the vowel presets from the figure-4 vowel images.

``jtongue presets build`` digitises the seven clean figure-4 images of ``data_synthetic``, fits
each with the default palate, and writes ``jtongue/presets/vowels.json`` (params and two-sided
RMS per vowel) and ``jtongue/presets/vowels.png`` (an overlay of the seven fits).
"""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path

from jtongue import InputError
from jtongue._io import write_text_atomic
from jtongue.geometry import Palate
from jtongue.model import ShapeParams
from jtongue.presets import PRESET_FILE, VOWELS

from ._api import fit_contour, initial_pose
from ._result import FitResult

#: Candidate surface thicknesses (rho/V0, mm) shared by all seven presets.  One thickness for
#: every vowel keeps the presets one tongue whose skeleton moves (interpolating presets of
#: different thickness would inflate and deflate it); the build keeps the candidate whose worst
#: vowel fits best.  The thin neutral tongue (10 mm) cannot follow the drawn outlines' wide
#: curves with three segments (about 0.6 mm RMS), 15-17 mm can (about 0.4 mm).
PRESET_THICKNESS_MM = (13.0, 15.0, 17.0)
#: A drawn outline's tip region is ambiguous (where the dorsum ends and the tip cap begins),
#: so both readings are tried: the model's tip held to the drawn end, or left free past it.
TIP_MODES = ("visible", "missing")
#: Prior weight of the preset fits: stronger than a plain fit's, so that the skeletons of the
#: presets stay tongue-like (a drawn outline says little about the chain inside it).
PRESET_PRIOR_WEIGHT = 0.1
#: The fields a preset fit moves: the thickness is fixed per build (above).
PRESET_FREE = ("x0", "y0", "l1", "l2", "l3", "a1", "a2", "a3")


def preset_dir() -> Path:
    """Folder of the preset files inside the installed ``jtongue`` package."""
    return Path(str(resources.files("jtongue.presets")))


def fit_vowel_images(image_dir: str | os.PathLike | None = None) -> dict[str, FitResult]:
    """Digitise and fit the seven clean figure-4 vowel images; ARPAbet name -> FitResult."""
    palate = Palate.default()
    contours = digitise_vowel_images(image_dir)
    best: dict[str, FitResult] | None = None
    for t in PRESET_THICKNESS_MM:
        base = ShapeParams.default().replace(V0=float(ShapeParams.default().rho) / t)
        results = {}
        for name, contour in contours.items():
            init = initial_pose(contour, base=base, fit_thickness=False)  # one thickness
            fits = [fit_contour(contour, init=init, free=PRESET_FREE, palate=palate, tip=tip,
                                prior_weight=PRESET_PRIOR_WEIGHT, name=f"{name}.png")
                    for tip in TIP_MODES]
            ok = [f for f in fits if f.converged] or fits
            results[name] = min(ok, key=lambda f: f.rms_mm)
        worst = max(r.rms_mm for r in results.values())
        if best is None or worst < max(r.rms_mm for r in best.values()):
            best = results
    return best


def presets_document(results: dict[str, FitResult]) -> dict:
    """The JSON document of ``vowels.json`` for a set of fits."""
    presets = {}
    for name, r in results.items():
        ipa, word = VOWELS[name]
        presets[name] = {
            "ipa": ipa,
            "word": word,
            "params": r.params.to_dict(),
            "rms_mm": round(r.rms_mm, 6),
            "max_mm": round(r.max_mm, 6),
            "converged": r.converged,
            "source": f"data_synthetic/figure4/clean/{name}.png",
        }
    return {
        "format": "jtongue.presets",
        "version": 1,
        "fitted_with": "fitting.fit_contour (two-sided loss, default palate)",
        "presets": presets,
    }


SPEAKER_FILE = "speaker.json"


def digitise_vowel_images(image_dir: str | os.PathLike | None = None) -> dict:
    """The seven clean figure-4 vowel images, digitised: ARPAbet name -> (N, 2) contour."""
    from data_synthetic import digitize
    from data_synthetic.dataset import dataset_path

    folder = Path(image_dir) if image_dir is not None else dataset_path("clean")
    contours = {}
    for name in VOWELS:
        image = folder / f"{name}.png"
        if not image.exists():
            raise InputError(f"figure-4 image {image} is missing; run `jtongue synth`")
        contours[name] = digitize(image)
    return contours


def build_speaker(out_dir: str | os.PathLike | None = None, *,
                  image_dir: str | os.PathLike | None = None, context_table: bool = True):
    """Fit the seven figure-4 vowels jointly (one speaker, the default palate), derive every
    consonant of :data:`jtongue.speaker.CONSONANT_PLACES` by contact from the speaker's rest
    pose and, with ``context_table``, every place's constriction on every vowel
    (:meth:`jtongue.coarticulation.SpeakerTargets.context_table`: what speech looks up
    instead of solving), and write ``speaker.json`` to ``out_dir`` (default: the package's
    preset folder).

    Returns the path and the :class:`fitting.SpeakerFit`.  A joint fit or a constriction that
    fails raises, so a broken speaker file is never written.
    """
    from jtongue.speaker import CONSONANT_PLACES, solve_constriction_from

    from ._speaker import fit_speaker

    out = Path(out_dir) if out_dir is not None else preset_dir()
    if not out.is_dir():
        raise InputError(f"preset folder {out} does not exist")
    fit = fit_speaker(digitise_vowel_images(image_dir), palate=Palate.default(),
                      name="figure 4")
    if not fit.converged:
        raise InputError(f"joint fit of the figure-4 vowels failed ({fit.message}); "
                         "speaker not written")
    speaker = fit.speaker.with_poses({"rest": fit.speaker.rest_pose()})
    poses = {}
    for phoneme, (place, gap) in CONSONANT_PLACES.items():
        # from the rest, else from the consonants of the same place and the vowels solved
        starts = [poses[p] for p, (pl, _) in CONSONANT_PLACES.items()
                  if pl == place and p in poses]
        starts += [speaker.pose(n) for n in fit.speaker.names]
        r = solve_constriction_from(speaker, place, "rest", gap, starts)
        if abs(r.achieved_gap_mm - gap) > 0.3 or r.max_penetration_mm > 0.3:
            raise InputError(f"constriction of {phoneme} ({place}, {gap} mm) missed: gap "
                             f"{r.achieved_gap_mm:.2f} mm, penetration "
                             f"{r.max_penetration_mm:.2f} mm; speaker not written")
        poses[phoneme] = r.pose
    speaker = speaker.with_poses(poses)
    if context_table:
        from jtongue.coarticulation import SpeakerTargets

        speaker = speaker.with_poses(SpeakerTargets(speaker).context_table())
    path = out / SPEAKER_FILE
    speaker.save(path)
    if out_dir is None:
        from jtongue import presets

        presets.reload()
    return path, fit


def build_presets(out_dir: str | os.PathLike | None = None, *,
                  image_dir: str | os.PathLike | None = None,
                  picture: bool = True) -> tuple[Path, dict[str, FitResult]]:
    """Fit the figure-4 vowels and write ``vowels.json`` (and ``vowels.png``) to ``out_dir``.

    ``out_dir`` defaults to the package's preset folder.  Fits that do not converge raise, so
    a broken preset file is never written.
    """
    out = Path(out_dir) if out_dir is not None else preset_dir()
    if not out.is_dir():
        raise InputError(f"preset folder {out} does not exist")
    results = fit_vowel_images(image_dir)
    failed = [k for k, r in results.items() if not r.converged]
    if failed:
        msgs = "; ".join(f"{k}: {results[k].message}" for k in failed)
        raise InputError(f"vowel fits did not converge ({msgs}); presets not written")
    doc = presets_document(results)
    path = out / PRESET_FILE
    write_text_atomic(path, json.dumps(doc, indent=2) + "\n")
    if picture:
        from .plot import plot_fits

        plot_fits(results, out / "vowels.png", Palate.default())
    if out_dir is None:
        from jtongue import presets

        presets.reload()
    return path, results
