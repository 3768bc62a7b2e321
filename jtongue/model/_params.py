"""Shape parameters of the tongue skeleton as one immutable pytree.

Units: millimetres for positions and lengths, radians for angles; ``rho`` is the charge
(potential x mm) and ``V0`` the iso-value of the surface, so ``rho / V0`` is roughly the
distance in mm of the surface from the middle of a skeleton triangle.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from .._io import read_json_source, write_text_atomic

#: Field names in the order of the flat vector view.
FIELDS: tuple[str, ...] = (
    "x0", "y0", "z0",
    "l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9",
    "a1", "a2", "a3",
    "c4", "c5", "c6", "c7", "c8", "c9",
    "rho", "V0",
)  # fmt: skip

#: Fields that must be strictly positive (lengths, charge, iso-value).
POSITIVE_FIELDS: tuple[str, ...] = (
    "l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8", "l9", "rho", "V0",
)  # fmt: skip

#: Physical unit of every field, written into JSON files for the reader.
UNITS: dict[str, str] = {
    **{k: "mm" for k in ("x0", "y0", "z0")},
    **{f"l{i}": "mm" for i in range(1, 10)},
    **{f"a{i}": "rad" for i in range(1, 4)},
    **{f"c{i}": "rad" for i in range(4, 10)},
    "rho": "potential*mm",
    "V0": "potential",
}

#: Short human descriptions (used by the shape tool and the docs).
DESCRIPTIONS: dict[str, str] = {
    "x0": "tip x (anterior)", "y0": "tip y (superior)", "z0": "tip z (lateral, left)",
    "l1": "anterior median length", "l2": "dorsal median length", "l3": "root median length",
    "l4": "front lateral, right", "l5": "front lateral, left",
    "l6": "middle lateral, right", "l7": "middle lateral, left",
    "l8": "back lateral, right", "l9": "back lateral, left",
    "a1": "blade orientation (from posterior, up +)",
    "a2": "bend at vl1 (convex +)", "a3": "bend at vl2 (convex +)",
    "c4": "front right coronal elevation", "c5": "front left coronal elevation",
    "c6": "middle right coronal elevation", "c7": "middle left coronal elevation",
    "c8": "back right coronal elevation", "c9": "back left coronal elevation",
    "rho": "charge", "V0": "iso-value",
}  # fmt: skip

_DEFAULT: dict[str, float] = {
    "x0": -14.0, "y0": -2.0, "z0": 0.0,
    "l1": 18.0, "l2": 22.0, "l3": 30.0,
    "l4": 15.0, "l5": 15.0, "l6": 16.0, "l7": 16.0, "l8": 12.0, "l9": 12.0,
    "a1": math.radians(15.0), "a2": math.radians(45.0), "a3": math.radians(55.0),
    "c4": -0.15, "c5": -0.15, "c6": -0.15, "c7": -0.15, "c8": -0.15, "c9": -0.15,
    "rho": 1.0, "V0": 0.1,
}  # fmt: skip


_DEFAULT_PARAMS = None


class ShapeParams(eqx.Module):
    """Shape parameters of the ten-point tongue skeleton (paper §3.2, DESIGN.md convention).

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
        Median lengths tip->vl1, vl1->vl2, vl2->vl3.
    l4 .. l9 : mm
        Lateral lengths: (l4, l5) at vl1, (l6, l7) at vl2, (l8, l9) at vl3; even index on the
        speaker's right (-z), odd index on the left (+z).
    a1 : rad
        Orientation of the first median edge in the sagittal plane, measured from the posterior
        direction (-x), positive upwards.
    a2, a3 : rad
        Turning angles between successive median edges at vl1 and vl2; positive bends the chain
        downwards, i.e. makes the dorsum convex.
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
        return jnp.asarray(value, dtype=jnp.float64)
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
