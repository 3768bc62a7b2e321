"""Shape parameters of the tongue skeleton as one immutable pytree, and the one table of
per-field facts (:data:`FIELD_INFO`).

Units: millimetres for positions and lengths, radians for angles; ``rho`` is the charge
(potential x mm) and ``V0`` the iso-value of the surface, so ``rho / V0`` is roughly the
distance in mm of the surface from the middle of a skeleton triangle.  Frame, angle convention
and segment names: docs/model.md ("Frame", "Shape parameters", "Skeleton").
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._io import read_json_source, write_text_atomic

#: The groups of :attr:`FieldInfo.group`, in order: the rigid placement of the skeleton in the
#: sagittal plane (``position``, ``orientation``), the three median segments of paper §3.1
#: (``anterior`` tip->vl1, ``middle`` vl1->vl2, ``dorsal`` vl2->vl3; each with the lateral
#: lengths and elevations at its back end and the bend there) and the ``charge``.
GROUPS: tuple[str, ...] = ("position", "orientation", "anterior", "middle", "dorsal", "charge")

#: The kinds of :attr:`FieldInfo.kind`, in order: what the field is, geometrically.
KINDS: tuple[str, ...] = ("tip", "median", "lateral", "coronal", "thickness")


@dataclass(frozen=True)
class FieldInfo:
    """Every fact about one shape parameter: one row of :data:`FIELD_INFO`.

    Attributes
    ----------
    name : str
        Field of :class:`ShapeParams`.
    unit : str
        Stored unit (``mm``, ``rad``, ``potential*mm``, ``potential``), written into JSON files.
    positive : bool
        Whether the value must be strictly positive (lengths, charge, iso-value).
    default : float
        Value in :meth:`ShapeParams.default`, stored unit.
    group : str
        One of :data:`GROUPS`: the segment (or the placement, or the charge) the field shapes;
        the coarticulation models move each group with its own velocity.
    kind : str
        One of :data:`KINDS`: tip position, median chain (length or angle), lateral length,
        coronal elevation, or thickness (charge and iso-value).
    slider : (float, float)
        Range of the shape tool's slider, in :attr:`slider_unit`.
    slider_unit : str
        Unit the slider shows: ``deg`` for angles (stored in radians), else the stored unit, or
        ``""`` for the dimensionless-looking ``rho`` and ``V0``.
    fit_scale : float
        Typical size of a change in the contour fit's solver units (log-units for positive
        fields, whose logarithm the solver moves).
    prior_sigma : float
        Width of the fit's prior around the neutral tongue in scaled units (``inf``: no prior).
    perturbation : float or None
        Half-width of the uniform perturbation of :func:`data_synthetic.model.random_params`,
        stored unit (relative when :attr:`multiplicative`); ``None``: the field is not perturbed.
    multiplicative : bool
        The perturbation is ``value * (1 + u)`` rather than ``value + u``.
    description : str
        Short human description (the shape tool and the docs show it).
    """

    name: str
    unit: str
    positive: bool
    default: float
    group: str
    kind: str
    slider: tuple[float, float]
    slider_unit: str
    fit_scale: float
    prior_sigma: float
    perturbation: float | None
    multiplicative: bool
    description: str

    @property
    def slider_scale(self) -> float:
        """Slider value per unit of the stored value (``180 / pi`` for angles, else 1)."""
        return 180.0 / math.pi if self.slider_unit == "deg" else 1.0


def _row(name: str, unit: str, default: float, group: str, kind: str,
         slider: tuple[float, float, str], fit: tuple[float, float],
         perturbation: float | None, description: str, *, positive: bool = False,
         multiplicative: bool = False) -> FieldInfo:
    return FieldInfo(name, unit, positive, default, group, kind, slider[:2], slider[2], *fit,
                     perturbation, multiplicative, description)


_INF = math.inf
_DEG10 = math.radians(10.0)  # synthetic perturbation of the median angles

#: Every per-field fact, one row per field in the order of the flat vector view.  Columns:
#: name, stored unit, default, group, kind, slider (lo, hi, unit), fit (scale, prior sigma),
#: synthetic perturbation half-width, description.
FIELD_INFO: Mapping[str, FieldInfo] = MappingProxyType({f.name: f for f in (
    _row("x0", "mm", -14.0, "position", "tip", (-40.0, 10.0, "mm"), (10.0, _INF), 4.0,
         "tip x (anterior)"),
    _row("y0", "mm", -2.0, "position", "tip", (-30.0, 15.0, "mm"), (10.0, _INF), 3.0,
         "tip y (superior)"),
    _row("z0", "mm", 0.0, "position", "tip", (-10.0, 10.0, "mm"), (10.0, _INF), None,
         "tip z (lateral, left)"),
    _row("l1", "mm", 18.0, "anterior", "median", (5.0, 35.0, "mm"), (0.3, 0.5), 3.0,
         "anterior median length (tip -> vl1)", positive=True),
    _row("l2", "mm", 22.0, "middle", "median", (5.0, 40.0, "mm"), (0.3, 0.5), 4.0,
         "middle median length (vl1 -> vl2)", positive=True),
    _row("l3", "mm", 30.0, "dorsal", "median", (10.0, 50.0, "mm"), (0.3, 0.5), 4.5,
         "dorsal median length (vl2 -> vl3, the root)", positive=True),
    _row("l4", "mm", 15.0, "anterior", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "anterior lateral length at vl1, right", positive=True),
    _row("l5", "mm", 15.0, "anterior", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "anterior lateral length at vl1, left", positive=True),
    _row("l6", "mm", 16.0, "middle", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "middle lateral length at vl2, right", positive=True),
    _row("l7", "mm", 16.0, "middle", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "middle lateral length at vl2, left", positive=True),
    _row("l8", "mm", 12.0, "dorsal", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "dorsal lateral length at vl3, right", positive=True),
    _row("l9", "mm", 12.0, "dorsal", "lateral", (3.0, 30.0, "mm"), (0.3, 0.5), 2.0,
         "dorsal lateral length at vl3, left", positive=True),
    _row("a1", "rad", math.radians(15.0), "orientation", "median", (-45.0, 90.0, "deg"),
         (0.3, 1.0), _DEG10, "orientation of the anterior segment (from posterior, up +)"),
    _row("a2", "rad", math.radians(45.0), "anterior", "median", (-45.0, 120.0, "deg"),
         (0.3, 1.0), _DEG10, "bend at vl1, anterior to middle segment (convex +)"),
    _row("a3", "rad", math.radians(55.0), "middle", "median", (-45.0, 120.0, "deg"),
         (0.3, 1.0), _DEG10, "bend at vl2, middle to dorsal segment (convex +)"),
    _row("c4", "rad", -0.15, "anterior", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "anterior right coronal elevation"),
    _row("c5", "rad", -0.15, "anterior", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "anterior left coronal elevation"),
    _row("c6", "rad", -0.15, "middle", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "middle right coronal elevation"),
    _row("c7", "rad", -0.15, "middle", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "middle left coronal elevation"),
    _row("c8", "rad", -0.15, "dorsal", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "dorsal right coronal elevation"),
    _row("c9", "rad", -0.15, "dorsal", "coronal", (-70.0, 70.0, "deg"), (0.3, 1.0), 0.12,
         "dorsal left coronal elevation"),
    _row("rho", "potential*mm", 1.0, "charge", "thickness", (0.3, 3.0, ""), (0.3, 0.5), 0.08,
         "charge", positive=True, multiplicative=True),
    _row("V0", "potential", 0.1, "charge", "thickness", (0.03, 0.3, ""), (0.3, 0.5), 0.06,
         "iso-value", positive=True, multiplicative=True),
)})

#: Field names in the order of the flat vector view.
FIELDS: tuple[str, ...] = tuple(FIELD_INFO)

#: Fields that must be strictly positive (lengths, charge, iso-value).
POSITIVE_FIELDS: tuple[str, ...] = tuple(f.name for f in FIELD_INFO.values() if f.positive)

#: Physical unit of every field, written into JSON files for the reader.
UNITS: dict[str, str] = {f.name: f.unit for f in FIELD_INFO.values()}

#: Short human descriptions (used by the shape tool and the docs).
DESCRIPTIONS: dict[str, str] = {f.name: f.description for f in FIELD_INFO.values()}

_DEFAULT: dict[str, float] = {f.name: f.default for f in FIELD_INFO.values()}


_DEFAULT_PARAMS = None


class ShapeParams(eqx.Module):
    """Shape parameters of the ten-point tongue skeleton (paper §3.2; docs/model.md, "Skeleton").

    Every field is a scalar (or, for a batch, an array with one leading axis shared by all
    fields).  The class is an :class:`equinox.Module`, hence a frozen dataclass and a JAX pytree:
    it passes through ``jit``, ``vmap`` and ``grad`` unchanged.  Built from plain numbers, the
    fields are read-only float64 NumPy arrays (no device transfer per field); JAX arrays and
    tracers stay JAX arrays.

    Attributes
    ----------
    x0, y0, z0 : mm
        Tip position ``vl[0]``.
    l1, l2, l3 : mm
        Median lengths of the anterior (tip->vl1), middle (vl1->vl2) and dorsal (vl2->vl3)
        segments; vl3 is the root.
    l4 .. l9 : mm
        Lateral lengths: (l4, l5) at vl1 (anterior), (l6, l7) at vl2 (middle), (l8, l9) at vl3
        (dorsal); even index on the speaker's right (-z), odd index on the left (+z).
    a1 : rad
        Orientation of the first median edge in the sagittal plane, measured from the posterior
        direction (-x), positive upwards.
    a2, a3 : rad
        Turning angles between successive median edges at vl1 (anterior to middle) and vl2
        (middle to dorsal); positive bends the chain downwards, i.e. makes the dorsum convex.
    c4 .. c9 : rad
        Coronal elevation of each lateral edge out of the horizontal, in the plane through its
        median point perpendicular to the median; positive raises the edge (cupping).
    rho : potential*mm
        Charge of every skeleton triangle.
    V0 : potential
        Iso-value of the tongue surface ``f = V0``.
    """

    x0: Any
    y0: Any
    z0: Any
    l1: Any
    l2: Any
    l3: Any
    l4: Any
    l5: Any
    l6: Any
    l7: Any
    l8: Any
    l9: Any
    a1: Any
    a2: Any
    a3: Any
    c4: Any
    c5: Any
    c6: Any
    c7: Any
    c8: Any
    c9: Any
    rho: Any
    V0: Any

    # ------------------------------------------------------------------ construction
    @classmethod
    def default(cls) -> ShapeParams:
        """A neutral, schwa-like tongue that sits inside :meth:`Palate.default`."""
        if cls is not ShapeParams:
            return cls.from_dict(_DEFAULT)
        global _DEFAULT_PARAMS
        if _DEFAULT_PARAMS is None:  # immutable (read-only leaves), so one instance serves all
            _DEFAULT_PARAMS = cls.from_dict(_DEFAULT)
        return _DEFAULT_PARAMS

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], *, base: ShapeParams | None = None,
                  validate: bool = True) -> ShapeParams:
        """Build from a mapping of field name to value.

        Missing fields are taken from ``base`` (default :meth:`default`); unknown names raise.
        """
        unknown = sorted(set(values) - set(FIELDS))
        if unknown:
            raise InputError(
                f"unknown ShapeParams field(s) {unknown}; valid fields are {list(FIELDS)}"
            )
        # the base's fields as pytree leaves (FIELDS order): equinox's attribute access and
        # bound methods cost microseconds each, and fits build thousands of parameter sets
        fallback = (dict(zip(FIELDS, jax.tree_util.tree_leaves(base), strict=True))
                    if base is not None else _DEFAULT)
        merged = {name: values[name] if name in values else fallback[name] for name in FIELDS}
        if cls is ShapeParams:
            # Unflattening the pytree builds the same frozen module as equinox's __init__ (the
            # class has no converters or checks) in a tenth of the time: fits build thousands
            # of parameter sets on the host.
            params = jax.tree_util.tree_unflatten(_treedef(), [_leaf(merged[k]) for k in FIELDS])
        else:
            params = cls(**{k: _leaf(v) for k, v in merged.items()})
        if validate:
            type(params).validate(params)
        return params

    def replace(self, **changes: Any) -> ShapeParams:
        """A copy with the named fields changed (validated)."""
        return type(self).from_dict(changes, base=self)

    # ------------------------------------------------------------------ views
    def to_dict(self) -> dict[str, float]:
        """Field name -> Python float (scalar parameters only)."""
        return {k: float(np.asarray(getattr(self, k))) for k in FIELDS}

    def as_vector(self) -> jnp.ndarray:
        """Flat vector in :data:`FIELDS` order (trailing axis for batched parameters)."""
        return params_to_vector(self)

    @classmethod
    def from_vector(cls, vector: Any) -> ShapeParams:
        """Inverse of :meth:`as_vector` (no validation, so it is usable under ``jit``)."""
        return vector_to_params(vector)

    def validate(self) -> ShapeParams:
        """Raise ``ValueError`` naming the first invalid field; return ``self`` otherwise."""
        try:  # all fields at once (the common case: every field valid)
            values = np.array([np.asarray(v, dtype=float)
                               for v in jax.tree_util.tree_leaves(self)])
            if np.all(np.isfinite(values)) and np.all(values[_POSITIVE_INDEX] > 0):
                return self
        except ValueError:  # fields of different shapes: check them one by one
            pass
        for name in FIELDS:
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise InputError(f"ShapeParams.{name} must be finite, got {value.tolist()}")
            if name in POSITIVE_FIELDS and np.any(value <= 0):
                raise InputError(
                    f"ShapeParams.{name} must be > 0 ({UNITS[name]}), got {value.tolist()}"
                )
        return self

    # ------------------------------------------------------------------ JSON
    def to_json(self, path: str | os.PathLike | None = None) -> str:
        """Serialise to JSON text; with ``path`` also write it atomically."""
        doc = {
            "format": "jtongue.ShapeParams",
            "version": 1,
            "units": UNITS,
            "params": self.to_dict(),
        }
        text = json.dumps(doc, indent=2) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    @classmethod
    def from_json(cls, source: str | os.PathLike | Mapping[str, Any]) -> ShapeParams:
        """Read parameters from a JSON file path, JSON text or an already parsed mapping.

        Accepts the document written by :meth:`to_json` or a flat ``{field: value}`` mapping;
        fields left out take their :meth:`default` value.
        """
        doc, where = read_json_source(source, "params")
        if not isinstance(doc, Mapping):
            raise InputError(f"{where}: expected a JSON object")
        values = doc.get("params", doc)
        values = {k: v for k, v in values.items() if k not in ("format", "version", "units")}
        for k, v in values.items():
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise InputError(f"{where}: field {k!r} must be a number, got {v!r}")
        try:
            return cls.from_dict(values)
        except ValueError as exc:
            raise InputError(f"{where}: {exc}") from exc


_POSITIVE_INDEX = np.array([FIELDS.index(k) for k in POSITIVE_FIELDS])


_TREEDEF = None


def _treedef():
    global _TREEDEF
    if _TREEDEF is None:
        _TREEDEF = jax.tree_util.tree_structure(ShapeParams(**{k: 0.0 for k in FIELDS}))
    return _TREEDEF


def host_params(vector: np.ndarray, *, validate: bool = True) -> ShapeParams:
    """:class:`ShapeParams` from a flat (len(FIELDS),) vector on the host (NumPy leaves).

    The same parameters as ``ShapeParams.from_dict(dict(zip(FIELDS, vector)))`` without the
    per-field conversions: the leaves are read-only 0-d views of one float64 copy of
    ``vector``.  Fits build thousands of parameter sets on the host.
    """
    v = np.array(vector, dtype=np.float64)
    if v.shape != (len(FIELDS),):
        raise InputError(f"a ShapeParams vector has {len(FIELDS)} entries, got shape {v.shape}")
    v.flags.writeable = False
    params = jax.tree_util.tree_unflatten(_treedef(), [v[i, ...] for i in range(len(FIELDS))])
    if validate and not (np.all(np.isfinite(v)) and np.all(v[_POSITIVE_INDEX] > 0)):
        params.validate()  # raises, naming the field
    return params


def host_vector(params: ShapeParams) -> np.ndarray:
    """The flat parameter vector (FIELDS order) of scalar parameters, as a NumPy array."""
    # the pytree leaves are the fields in FIELDS order (equinox's attribute access is slow)
    return np.array([float(v) for v in jax.tree_util.tree_leaves(params)])


def _leaf(value: Any):
    """A field value as float64: JAX arrays (and tracers) stay JAX arrays, anything else becomes
    a NumPy array (building parameters on the host then costs no device transfers)."""
    if isinstance(value, jax.Array):
        return jnp.asarray(value, dtype=float)
    out = np.array(value, dtype=np.float64)  # a copy, read-only: the pytree is immutable
    out.flags.writeable = False
    return out


def params_to_vector(params: ShapeParams) -> jnp.ndarray:
    """The one conversion of :class:`ShapeParams` to a flat vector (fields in FIELDS order)."""
    return jnp.stack([jnp.asarray(getattr(params, k)) for k in FIELDS], axis=-1)


def vector_to_params(vector: Any) -> ShapeParams:
    """The one conversion of a flat vector (trailing axis of length 23) to ShapeParams."""
    vector = jnp.asarray(vector)
    if vector.shape[-1] != len(FIELDS):
        raise InputError(f"expected a vector of {len(FIELDS)} values, got shape {vector.shape}")
    return ShapeParams(**{k: vector[..., i] for i, k in enumerate(FIELDS)})


def field_mask(names: Sequence[str]) -> np.ndarray:
    """Boolean mask over :data:`FIELDS` that is True for the named fields."""
    unknown = sorted(set(names) - set(FIELDS))
    if unknown:
        raise InputError(f"unknown ShapeParams field(s) {unknown}; valid: {list(FIELDS)}")
    return np.array([k in names for k in FIELDS])
