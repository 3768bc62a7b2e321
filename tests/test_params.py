import dataclasses
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jtongue
from jtongue.model import FIELDS, field_mask


def test_default_has_every_field_and_round_trips_through_vector():
    p = jtongue.ShapeParams.default()
    v = p.as_vector()
    assert v.shape == (len(FIELDS),)
    q = jtongue.ShapeParams.from_vector(v)
    assert q.to_dict() == p.to_dict()


def test_json_round_trip_through_file(tmp_path):
    p = jtongue.ShapeParams.default().replace(l2=25.5, a3=0.7)
    path = tmp_path / "p.json"
    p.to_json(path)
    doc = json.loads(path.read_text())
    assert doc["units"]["l2"] == "mm" and doc["units"]["a3"] == "rad"
    q = jtongue.ShapeParams.from_json(path)
    assert q.to_dict() == p.to_dict()
    assert jtongue.ShapeParams.from_json(path.read_text()).to_dict() == p.to_dict()


def test_flat_mapping_with_missing_fields_takes_defaults():
    q = jtongue.ShapeParams.from_json({"l1": 20.0})
    assert q.l1 == 20.0 and q.l2 == jtongue.ShapeParams.default().l2


@pytest.mark.parametrize(
    "change, field",
    [({"l3": -1.0}, "l3"), ({"l7": 0.0}, "l7"), ({"a2": math.nan}, "a2"), ({"V0": 0.0}, "V0"),
     ({"rho": -2.0}, "rho"), ({"x0": math.inf}, "x0")],
)
def test_invalid_values_name_the_field(change, field):
    with pytest.raises(ValueError, match=rf"ShapeParams\.{field}"):
        jtongue.ShapeParams.default().replace(**change)


def test_unknown_field_and_bad_json_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown ShapeParams field"):
        jtongue.ShapeParams.from_dict({"l10": 1.0})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        jtongue.ShapeParams.from_json(bad)
    bad.write_text(json.dumps({"params": {"l1": "long"}}))
    with pytest.raises(ValueError, match="'l1' must be a number"):
        jtongue.ShapeParams.from_json(bad)
    with pytest.raises(ValueError, match="cannot read params file"):
        jtongue.ShapeParams.from_json(tmp_path / "missing.json")


def test_field_mask_selects_named_fields():
    m = field_mask(["l1", "a2"])
    assert m.sum() == 2 and m[FIELDS.index("l1")] and m[FIELDS.index("a2")]
    with pytest.raises(ValueError):
        field_mask(["nope"])


def test_params_are_a_pytree_that_vmaps():
    import jax

    batch = jax.tree_util.tree_map(
        lambda x: np.stack([x, x + 1.0]), jtongue.ShapeParams.default()
    )
    pts = jtongue.skeleton(batch)
    assert pts.shape == (2, 10, 3)
    np.testing.assert_allclose(pts[1, 0], np.asarray(pts[0, 0]) + 1.0)


def test_host_params_are_immutable_and_jax_values_stay_jax():
    p = jtongue.ShapeParams.default()
    with pytest.raises(ValueError):
        p.x0[()] = 5.0  # read-only leaves: a shared default cannot be changed by accident
    q = p.replace(x0=-10.0)
    assert float(q.x0) == -10.0 and float(jtongue.ShapeParams.default().x0) == float(p.x0)
    r = jtongue.ShapeParams.from_dict({"x0": jnp.asarray(-9.0)})
    assert isinstance(r.x0, jax.Array) and float(r.x0) == -9.0


def test_from_dict_builds_the_same_frozen_module_as_the_constructor():
    import dataclasses

    import equinox as eqx

    values = {k: float(i + 1) for i, k in enumerate(FIELDS)}
    built = jtongue.ShapeParams.from_dict(values)
    direct = jtongue.ShapeParams(**values)
    assert type(built) is jtongue.ShapeParams
    assert eqx.tree_equal(built, jax.tree_util.tree_map(np.asarray, direct))
    assert jax.tree_util.tree_structure(built) == jax.tree_util.tree_structure(direct)
    assert built.to_dict() == values
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.x0 = 0.0
    # it passes through jit like any other instance
    assert float(jax.jit(lambda p: p.l1 + p.V0)(built)) == values["l1"] + values["V0"]
    # replace keeps the other fields and validates the new ones
    assert built.replace(l2=7.0).to_dict() == {**values, "l2": 7.0}
    with pytest.raises(ValueError, match="l2"):
        built.replace(l2=0.0)


def test_field_info_is_the_one_table_the_field_lists_come_from():
    from jtongue.model import (
        DESCRIPTIONS,
        FIELD_INFO,
        GROUPS,
        KINDS,
        POSITIVE_FIELDS,
        UNITS,
        ShapeParams,
    )

    # the pytree leaves are the fields in FIELDS order (host_params relies on it)
    assert tuple(f.name for f in dataclasses.fields(ShapeParams)) == FIELDS == tuple(FIELD_INFO)
    assert all(name == info.name for name, info in FIELD_INFO.items())
    assert POSITIVE_FIELDS == ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9", "rho", "V0")
    assert UNITS == {k: FIELD_INFO[k].unit for k in FIELDS}
    assert DESCRIPTIONS == {k: FIELD_INFO[k].description for k in FIELDS}
    assert ShapeParams.default().to_dict() == {k: FIELD_INFO[k].default for k in FIELDS}
    for info in FIELD_INFO.values():
        assert info.group in GROUPS and info.kind in KINDS, info.name
        lo, hi = info.slider
        assert lo < info.default * info.slider_scale < hi, info.name
        assert lo > 0 or not info.positive, info.name  # no slider position is invalid
        assert (info.slider_unit == "deg") == (info.unit == "rad"), info.name
        assert info.perturbation is None or info.perturbation > 0, info.name
        assert not info.multiplicative or info.perturbation is not None, info.name
        assert info.fit_scale > 0 and info.prior_sigma > 0, info.name


def test_segment_names_are_the_same_in_groups_and_descriptions():
    # paper §3.1: l1 (tip->vl1) is the anterior segment, l2 (vl1->vl2) the middle one and
    # l3 (vl2->vl3) the dorsal one; each segment's laterals and elevations sit at its back end.
    from jtongue.model import FIELD_INFO

    segments = {"anterior": ("l1", "l4", "l5", "c4", "c5"),
                "middle": ("l2", "l6", "l7", "c6", "c7"),
                "dorsal": ("l3", "l8", "l9", "c8", "c9")}
    for segment, names in segments.items():
        for name in names:
            info = FIELD_INFO[name]
            assert info.group == segment, name
            assert info.description.split()[0] == segment, name
    assert FIELD_INFO["a2"].group == "anterior" and FIELD_INFO["a3"].group == "middle"
    for word in ("front", "back", "blade", "root median"):
        assert not any(word in f.description for f in FIELD_INFO.values()), word


def test_fit_columns_follow_the_solver_units():
    # positions move in mm (scale 10, no prior); positive fields in log-units; angles in rad
    from jtongue.model import FIELD_INFO

    for info in FIELD_INFO.values():
        if info.kind == "tip":
            assert (info.fit_scale, info.prior_sigma) == (10.0, math.inf), info.name
        elif info.positive:
            assert (info.fit_scale, info.prior_sigma) == (0.3, 0.5), info.name
        else:
            assert info.unit == "rad" and (info.fit_scale, info.prior_sigma) == (0.3, 1.0)


def _doc_row(info) -> str:
    """One row of the field table in docs/model.md, rendered from FIELD_INFO."""
    angle = info.unit == "rad"
    default = f"{info.default:.4g}" + (f" ({math.degrees(info.default):.3g}°)" if angle else "")
    lo, hi = info.slider
    slider = f"{lo:g} … {hi:g} {info.slider_unit}".rstrip()
    prior = "∞" if math.isinf(info.prior_sigma) else f"{info.prior_sigma:g}"
    if info.perturbation is None:
        synthetic = "—"
    elif info.multiplicative:
        synthetic = f"±{100 * info.perturbation:g} %"
    elif angle:
        synthetic = f"±{math.degrees(info.perturbation):.3g}°"
    else:
        synthetic = f"±{info.perturbation:g} {info.unit}"
    return (f"| `{info.name}` | {info.unit} | {default} | {info.group} | {info.kind} | {slider} | "
            f"{info.fit_scale:g} / {prior} | {synthetic} | {info.description} |")


def test_the_field_table_of_the_docs_is_field_info():
    from pathlib import Path

    from jtongue.model import FIELD_INFO

    text = (Path(__file__).parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| `")
            and line.split("`")[1] in FIELD_INFO and line.count("|") == 10]
    assert rows == [_doc_row(info) for info in FIELD_INFO.values()]
