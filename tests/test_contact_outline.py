"""Consonant contacts on any palate: the contact sites read against the palate's landmarks.

The outline palate here is Maeda's speaker (``data_synthetic.maeda.wall``: pharyngeal wall,
velum, hard palate, alveolar ridge and upper incisor, in the project frame).
"""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from data_synthetic import maeda
from jtongue import InputError, ShapeParams, skeleton
from jtongue.cli import main
from jtongue.coarticulation import ContactSite, TongueTargets, contact_point, surface_distance
from jtongue.geometry import Palate
from jtongue.speech import INVENTORY

#: The consonants whose sites are landmarks, and those landmarks.
ON_LANDMARKS = {"T": "alveolar", "S": "alveolar", "SH": "postalveolar", "K": "velar"}
#: Consonants whose sites lie between two landmarks (dental, bunched /r/, labio-velar /w/).
BETWEEN = {"TH": ("incisor", "alveolar"), "R": ("postalveolar", "palatal"),
           "W": ("velar", "uvular")}


@pytest.fixture(scope="module")
def outline() -> Palate:
    return Palate.from_contour(maeda.wall())


@pytest.fixture(scope="module")
def outline_targets(outline) -> TongueTargets:
    return TongueTargets(palate=outline)


def _on_palate_mm(palate: Palate, point: np.ndarray) -> float:
    return abs(float(palate.midsagittal_excess(jnp.asarray(point[None]))[0]))


def _miss_mm(targets: TongueTargets, phoneme: str, v: np.ndarray) -> float:
    """How far (mm, along the contact normal) the iso-surface f = V0 ends short of the aimed
    point (the site plus the manner's depth); negative: beyond it."""
    point, n = contact_point(targets.site(phoneme), targets.palate)
    aim = point + targets.config.contact_depth_mm[INVENTORY[phoneme].manner] * n
    return 10.0 - surface_distance(v, aim - 10.0 * n, n)


@pytest.mark.parametrize("phoneme", sorted(ON_LANDMARKS))
def test_outline_consonant_targets_reach_their_landmarks(outline_targets, outline, phoneme):
    place = ON_LANDMARKS[phoneme]
    point, n = contact_point(outline_targets.site(phoneme), outline)
    np.testing.assert_array_equal(point, outline.landmarks[place])
    np.testing.assert_array_equal(n, -outline.landmark_normal(place))
    assert _on_palate_mm(outline, point) < 1e-6
    neutral = outline_targets.neutral
    for context in (None, "IY", "UW", "AA"):
        ctx = None if context is None else outline_targets.target(context)
        v = outline_targets.target(phoneme, context=ctx)
        assert np.all(np.isfinite(v)) and np.abs(v - neutral).max() > 0.1, (phoneme, context)
        # After an open vowel the root, pulled back and down, holds the dorsum back in this
        # speaker's long tract: /k/ ends 0.32 mm short of its aim (still 0.68 mm into the
        # velum); elsewhere the surface reaches the aim within 0.3 mm.
        tol = 0.5 if context == "AA" else 0.3
        assert abs(_miss_mm(outline_targets, phoneme, v)) < tol, (phoneme, context)


@pytest.mark.parametrize("phoneme", sorted(BETWEEN))
def test_outline_sites_between_landmarks_lie_on_the_outline_between_them(
        outline_targets, outline, phoneme):
    a, b = (outline.landmarks[k] for k in BETWEEN[phoneme])
    point, n = contact_point(outline_targets.site(phoneme), outline)
    assert _on_palate_mm(outline, point) < 1e-6
    gap = float(np.linalg.norm(b - a))
    assert 0.0 < np.linalg.norm(point - a) < gap and 0.0 < np.linalg.norm(point - b) < gap
    assert abs(float(np.linalg.norm(n)) - 1.0) < 1e-12
    assert float(n @ outline.landmark_normal(BETWEEN[phoneme][0])) < -0.9  # away from the tongue
    for context in (None, "IY"):
        v = outline_targets.target(phoneme, context=outline_targets.target(context)
                                   if context else None)
        assert abs(_miss_mm(outline_targets, phoneme, v)) < 0.3, (phoneme, context)


@pytest.mark.parametrize("phoneme", ["SH", "CH", "R"])
def test_outline_contact_edge_stays_behind_the_incisor_and_ridge(outline_targets, outline,
                                                                 phoneme):
    # A blade contact behind the ridge must not push the tip through the teeth in front of
    # the alveolar place (the sphere palate's teeth strip does this for the default palate).
    alv = outline.landmarks["alveolar"]
    into = outline.landmark_normal("alveolar")
    forward = np.array([-into[1], into[0]])
    for context in (None, "IY", "AA", "UW"):
        ctx = None if context is None else outline_targets.target(context)
        p = ShapeParams.from_vector(jnp.asarray(outline_targets.target(phoneme, context=ctx)))
        med = np.asarray(skeleton(p))[:4, :2]
        beyond = np.asarray(outline.midsagittal_excess(jnp.asarray(med))) + float(p.rho / p.V0)
        front = (med - alv) @ forward > 0
        assert np.all(beyond[front] < 0.1), (phoneme, context, beyond.round(2))


def test_sphere_sites_are_its_strip_and_dome_exactly_on_the_landmarks():
    palate = Palate.default()
    o, u = np.asarray(palate.teeth_origin)[:2], np.asarray(palate.teeth_up)[:2]
    h, c, r = float(palate.teeth_height), np.asarray(palate.center)[:2], float(palate.radius)
    # On a landmark: the very same numbers as the strip and the dome give.
    point, n = contact_point(ContactSite("teeth", 1.0, 0, 0.0), palate)
    np.testing.assert_array_equal(point, o + h * u)
    np.testing.assert_array_equal(n, -np.asarray(palate.teeth_normal)[:2])
    for deg in (60.0, 80.0, 112.0, 140.0):
        dome = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        point, n = contact_point(ContactSite("dome", deg, 1, 0.0), palate)
        np.testing.assert_array_equal(point, c + r * dome)
        np.testing.assert_array_equal(n, dome)
    # Between and beyond the landmarks: on the strip at that fraction, on the dome at that
    # angle (up to rounding).
    for where in (-0.3, 0.2, 0.55, 1.4):
        point, n = contact_point(ContactSite("teeth", where, 0, 0.0), palate)
        np.testing.assert_allclose(point, o + where * h * u, atol=1e-12)
        np.testing.assert_allclose(n, -np.asarray(palate.teeth_normal)[:2], atol=1e-12)
    for deg in (45.0, 68.0, 95.0, 115.0, 130.0, 155.0):
        dome = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        point, n = contact_point(ContactSite("dome", deg, 1, 0.0), palate)
        np.testing.assert_allclose(point, c + r * dome, atol=1e-12)
        np.testing.assert_allclose(n, dome, atol=1e-12)


def test_outline_that_stops_behind_the_ridge_still_gives_every_consonant():
    # A trace that ends behind the alveolar ridge, without the incisor: the teeth sites fall
    # on its anterior end, and there are no teeth to hold the tip back.
    wall = maeda.wall()
    palate = Palate.from_contour(wall[wall[:, 0] <= -22.0])
    assert float(palate.incisal) == 0.0
    targets = TongueTargets(palate=palate)
    for phoneme in ("T", "TH", "SH", "K", "R", "W"):
        point, _ = contact_point(targets.site(phoneme), palate)
        v = targets.target(phoneme)
        assert np.all(np.isfinite(v)), phoneme
        assert abs(_miss_mm(targets, phoneme, v)) < 0.3, phoneme
        if phoneme in ("T", "TH"):
            np.testing.assert_allclose(point, palate.landmarks["incisor"], atol=1e-9)


def test_unknown_contact_surface_is_an_input_error(outline):
    with pytest.raises(InputError, match="ContactSite.surface must be 'teeth' or 'dome'"):
        contact_point(ContactSite("lips", 0.5, 0, 0.0), outline)


def test_cli_speech_with_an_outline_palate_file(tmp_path, capsys):
    csv = tmp_path / "wall.csv"
    csv.write_text("x_mm,y_mm\n" + "".join(f"{x},{y}\n" for x, y in maeda.wall()))
    out = tmp_path / "tea.json"
    rc = main(["speech", "--palate", str(csv), "--text", "tea", "--backend", "cmudict",
               "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads(out.read_text())
    assert [k["phoneme"] for k in doc["keyframes"]][1:3] == ["T", "IY"]
