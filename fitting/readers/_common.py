"""What every reader shares: the raw result, reading the file, numbers and their line numbers."""

from __future__ import annotations

import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jtongue import InputError

#: Length units a contour file may be in, as mm per unit ("px" needs ``mm_per_px``).
UNIT_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
UNITS = (*UNIT_MM, "px")

#: Tokens that stand for a missing value (AAA writes ``*``).
MISSING = ("*", "", "nan", "NaN", "NA", "-")


@dataclass
class Raw:
    """A reader's result before the unit conversion.

    Attributes
    ----------
    frames : dict
        Frame / shape name -> (N, 2) points in the file's own units, missing points dropped.
    units : str
        The file's unit ("mm", "cm", "m" or "px").  Pixel coordinates are ``[col, row]`` with
        rows growing downwards.
    sequence : bool
        Whether the file is a sequence (frame names are its own) or one contour (key ``"0"``).
    times : dict
        Frame name -> time in the recording, s, for the frames whose time the file gives.
    numbers : dict
        Frame name -> video frame number from 0, for files that number their frames but give
        no times (DeepLabCut): ``fps`` turns them into times.
    """

    frames: dict[str, np.ndarray]
    units: str = "mm"
    sequence: bool = True
    notes: list[str] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=dict)
    numbers: dict[str, int] = field(default_factory=dict)


def read_bytes(path: Path) -> bytes:
    """The file's bytes, or ``InputError`` naming it."""
    try:
        return path.read_bytes()
    except IsADirectoryError:
        raise InputError(f"{path} is a folder, not a contour file") from None
    except OSError as exc:
        raise InputError(f"cannot read contour file {path}: {exc.strerror or exc}") from None


def decode_text(path: Path, data: bytes) -> str:
    """``data`` as text (UTF-8, else Latin-1); binary data is an ``InputError``."""
    if b"\x00" in data[:65536]:
        raise InputError(f"{path}: binary data where text was expected (NUL bytes); is this "
                         "the right file or --format?")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _is_data(line: str, comments: bool = True) -> bool:
    return bool(line.strip()) and not (comments and line.lstrip().startswith("#"))


def first_line(path: Path, data: bytes | None) -> tuple[str, int, str]:
    """The file's text and its first data line (number, text); an empty file is an
    :class:`InputError` naming it."""
    text = decode_text(path, read_bytes(path) if data is None else data)
    head = data_lines(text, limit=1)
    if not head:
        raise InputError(f"{path}: the file is empty")
    lineno, line = head[0]
    return text, lineno, line


def data_lines(text: str, limit: int | None = None, *, comments: bool = True
               ) -> list[tuple[int, str]]:
    """``(line number, line)`` of the lines that are neither blank nor (with ``comments``)
    ``#`` comments; the first ``limit`` of them."""
    out: list[tuple[int, str]] = []
    pos, lineno = 0, 0
    while pos <= len(text) and (limit is None or len(out) < limit):
        nl = text.find("\n", pos)
        line = text[pos:] if nl < 0 else text[pos:nl]
        lineno += 1
        if _is_data(line, comments):
            out.append((lineno, line.rstrip("\r")))
        if nl < 0:
            break
        pos = nl + 1
    return out


def body_after(text: str, lineno: int) -> tuple[str, int]:
    """The text after line ``lineno`` and the number of its first line."""
    pos = 0
    for _ in range(lineno):
        nl = text.find("\n", pos)
        if nl < 0:
            return "", lineno + 1
        pos = nl + 1
    return text[pos:], lineno + 1


class LineNumbers:
    """File line numbers of a body's data rows, worked out only when a message needs one."""

    def __init__(self, body: str, first: int, comments: bool = True):
        self._body, self._first, self._comments = body, first, comments
        self._numbers: list[int] | None = None

    def __getitem__(self, row: int) -> int:
        if self._numbers is None:
            self._numbers = [n + self._first - 1 for n, _ in
                             data_lines(self._body, comments=self._comments)]
        return self._numbers[row] if row < len(self._numbers) else self._first + row


def sniff_separator(line: str) -> str | None:
    """The field separator of a line: tab, ``;``, ``,`` or ``None`` for runs of whitespace."""
    for sep in ("\t", ";", ","):
        if sep in line:
            return sep
    return None


def split_fields(line: str, sep: str | None) -> list[str]:
    """The fields of a line, stripped."""
    return [f.strip() for f in (line.split(sep) if sep else line.split())]


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(inf|nan)$", re.I)


def is_number(token: str) -> bool:
    """Whether ``token`` is a decimal number (``inf``/``nan`` included)."""
    return bool(_NUMBER.match(token.strip()))


class Table:
    """Rows of a delimited body as parsed by pandas' C parser (numbers already as numbers)."""

    def __init__(self, path: Path, df, linenos: LineNumbers):
        self.path, self.df, self.linenos = path, df, linenos

    @property
    def shape(self) -> tuple[int, int]:
        return self.df.shape

    def text(self, cols: list[int]) -> np.ndarray:
        """The cells of ``cols`` as str (missing cells ``""``, whole numbers without ``.0``)."""
        out = []
        for c in cols:
            col = self.df[c]
            if col.dtype.kind == "f" and bool((col.dropna() % 1 == 0).all()) \
                    and bool((col.dropna().abs() < 2**53).all()):
                col = col.astype("Int64")
            out.append(col.astype(object).where(col.notna(), "").astype(str).to_numpy())
        return np.column_stack(out) if out else np.zeros((len(self.df), 0), dtype=str)

    def floats(self, cols: list[int], names: list[str], *,
               missing: tuple[str, ...] = MISSING) -> np.ndarray:
        """The cells of ``cols`` as float64: missing-value tokens NaN, anything else not a
        number an ``InputError`` naming the line and the column."""
        import pandas as pd

        out = np.empty((len(self.df), len(cols)))
        for j, c in enumerate(cols):
            col = self.df[c]
            if col.dtype.kind in "fiub":
                values = col.to_numpy(dtype=float, na_value=np.nan)
                bad = np.isnan(values) & (not missing)
            else:
                text = col.astype(object).where(col.notna(), "").astype(str).str.strip()
                values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float,
                                                                       na_value=np.nan)
                ok = text.isin(missing).to_numpy() | text.str.lower().eq("nan").to_numpy()
                bad = np.isnan(values) & ~ok
            if np.any(bad):
                r = int(np.argmax(bad))
                shown = col.iloc[r]
                shown = "" if pd.isna(shown) else str(shown)
                what = f"{shown!r}, not a number" if shown else "missing or NaN"
                raise InputError(f"{self.path}, line {self.linenos[r]}: {names[j]} is {what}")
            out[:, j] = values
        return out


def table(path: Path, body: str, first_line: int, sep: str | None, width: int, *,
          what: str, comments: bool = False, text_cols: tuple[int, ...] = ()) -> Table:
    """The rows of ``body`` (starting at file line ``first_line``), ``width`` fields each.

    Blank lines (and with ``comments`` ``#`` comments) are skipped; shorter rows are padded
    with missing cells, longer ones are an ``InputError`` naming the line.  ``text_cols`` are
    kept as written (metadata, names), the others parsed as numbers where they are.
    """
    import pandas as pd

    linenos = LineNumbers(body, first_line, comments)
    if not body.strip():
        raise InputError(f"{path}: no {what} rows")
    def parse(strict: bool):
        with warnings.catch_warnings():
            # pandas drops the extra fields of a long row with only a warning
            warnings.simplefilter("error" if strict else "ignore", pd.errors.ParserWarning)
            return pd.read_csv(
                io.StringIO(body), sep=r"\s+" if sep is None else sep, header=None,
                names=range(width), comment="#" if comments else None, skip_blank_lines=True,
                keep_default_na=False, na_values=["", "*", "nan", "NaN", "NA"], engine="c",
                skipinitialspace=sep is not None, index_col=False,
                dtype={c: str for c in text_cols if c < width} or None)

    try:
        try:
            df = parse(strict=True)
        except pd.errors.ParserWarning:
            # extra fields are fine when empty (a trailing tab), an error otherwise
            for lineno, line in data_lines(body, comments=comments):
                fields = split_fields(line, sep)
                if len(fields) > width and any(fields[width:]):
                    raise InputError(f"{path}, line {lineno + first_line - 1}: {len(fields)} "
                                     f"fields where {what} rows have {width}") from None
            df = parse(strict=False)
    except InputError:
        raise
    except pd.errors.ParserError as exc:
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(exc))
        if m:
            raise InputError(f"{path}, line {linenos[int(m.group(2)) - 1]}: {m.group(3)} "
                             f"fields where {what} rows have {m.group(1)}") from None
        raise InputError(f"{path}: cannot split the {what} rows into fields ({exc})") from None
    except (pd.errors.EmptyDataError, UnicodeError, ValueError, OverflowError) as exc:
        raise InputError(f"{path}: cannot read the {what} rows ({exc})") from None
    if df.empty:
        raise InputError(f"{path}: no {what} rows")
    return Table(path, df, linenos)


def finite_points(xy: np.ndarray) -> np.ndarray:
    """The rows of an (N, 2) array where both coordinates are given (missing points dropped)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return xy[~np.isnan(xy).any(axis=1)]


def frame_key(value: str) -> str:
    """A frame name: ``"3"`` for ``3``, ``3.0`` or ``"03"``, otherwise the text as given."""
    text = str(value).strip()
    try:
        f = float(text)
    except ValueError:
        return text
    if np.isfinite(f) and f == int(f):
        return str(int(f))
    return text


def group(path: Path, keys: np.ndarray, xy: np.ndarray, *, sort_numeric: bool = True
          ) -> dict[str, np.ndarray]:
    """Points grouped by frame key, frames in numeric order when every key is an integer
    (else in order of appearance), points in file order; missing points dropped."""
    keys = np.asarray(keys)
    uniq, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    names = [frame_key(u) for u in uniq.tolist()]
    if len(set(names)) < len(names):  # "1" and "1.0": the same frame
        canon = {n: i for i, n in reversed(list(enumerate(names)))}
        remap = np.array([canon[n] for n in names])
        inverse = remap[inverse]
        first = np.array([first[inverse == i].min() if np.any(inverse == i) else 0
                          for i in range(len(names))])
    inverse = inverse.ravel()
    present = np.unique(inverse)
    order = present[np.argsort(first[present], kind="stable")]
    if sort_numeric and all(re.fullmatch(r"-?\d+", names[u]) for u in order):
        order = present[np.argsort([int(names[u]) for u in present], kind="stable")]
    by = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[by], np.arange(len(names) + 1))
    return {names[u]: finite_points(xy[by[bounds[u]:bounds[u + 1]]]) for u in order}


def seconds(values) -> np.ndarray:
    """A column of a foreign format's time cells as float64 seconds: NaN where a cell is not a
    finite number (the time is extra information there, not needed for the contours)."""
    import pandas as pd

    col = values if isinstance(values, pd.Series) else pd.Series(np.asarray(values).ravel())
    if col.dtype.kind in "fiub":
        out = col.to_numpy(dtype=float, na_value=np.nan)
    else:
        text = col.astype(object).where(col.notna(), "").astype(str).str.strip()
        out = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    out = np.array(out, dtype=float)  # a writable copy
    out[~np.isfinite(out)] = np.nan
    return out


def first_times(names, times: np.ndarray) -> dict[str, float]:
    """Frame name -> the time of its first row, for the frames whose first row has one
    (``names`` and ``times`` one entry per row; names already frame keys)."""
    names = np.asarray(names, dtype=object)
    uniq, first = np.unique(names.astype(str), return_index=True)
    return {str(u): float(times[i]) for u, i in zip(uniq.tolist(), first.tolist(), strict=True)
            if np.isfinite(times[i])}


def unique_keys(names: list[str]) -> list[str]:
    """``names`` with repeats numbered (``"a"``, ``"a #2"``), so no frame is lost."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0) + 1
        seen[n] = k
        out.append(n if k == 1 else f"{n} #{k}")
    return out
