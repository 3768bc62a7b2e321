"""Which format a file is in, told by its content (the suffix only where content cannot)."""

from __future__ import annotations

from pathlib import Path

from jtongue import InputError

from ._aaa import looks_like_aaa
from ._common import data_lines, decode_text
from ._deeplabcut import HDF5_MAGIC, is_dlc_csv
from ._dicom import is_dicom
from ._ema import EST_MAGIC, MAT_MAGIC, POS_MAGIC
from ._getcontours import is_long, is_wide
from ._table import looks_like_table

#: Every format by name, with a one-line description (``format=`` / ``--format`` take these).
FORMATS: dict[str, str] = {
    "table": "point table: x_mm,y_mm[,frame] and its variants (comma, ';', tab or space; "
             "x/y, X/Y, mmX/mmY, x_cm/y_cm, x_px/y_px or no header)",
    "getcontours": "GetContours long export: FRAME TIME NOTE POINT X Y mmX mmY, tab-separated",
    "edgetrak": "EdgeTrak wide layout (GetContours): FRAME1<TAB><TAB>FRAME2.. / X Y X Y.. / "
                "rows of pixels",
    "aaa": "Articulate Assistant Advanced spline export: metadata columns, X1 Y1 .. Xn Yn "
           "(mm), '*' missing, header optional",
    "aaa-polar": "AAA spline export in polar form: R1 T1 .. Rn Tn (radius mm, angle) about "
                 "the probe origin",
    "deeplabcut": "DeepLabCut CSV: scorer / bodyparts / coords header rows, x y likelihood "
                  "(pixels)",
    "deeplabcut-h5": "DeepLabCut HDF5 (pandas 'df_with_missing', fixed or table layout; "
                     "pixels)",
    "image": "PNG / JPEG / TIFF / BMP / GIF contour image with its calibration sidecar "
             "NAME.json (digitised)",
    "dicom": "DICOM image: pixel data + PixelSpacing (digitised)",
    "carstens-pos": "EMA: Carstens AG500/AG501 .pos (AG50xDATA_V001-V003 header, float32 "
                    "x y z phi theta rms extra per channel)",
    "est-ema": "EMA: Edinburgh Speech Tools Track .ema (mngu0, MOCHA-TIMIT), binary or ascii",
    "hprc-mat": "EMA: Haskins HPRC .mat (struct array with NAME, SRATE, SIGNAL)",
}
#: The formats that hold sensor positions (read with ``read_sensors``), not contours.
EMA_FORMATS = frozenset({"carstens-pos", "est-ema", "hprc-mat"})

_IMAGE_MAGIC = (b"\x89PNG", b"\xff\xd8\xff", b"GIF8", b"BM", b"II*\x00", b"MM\x00*")


def _is_utf8(head: bytes) -> bool:
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        return exc.start >= len(head) - 3  # only a character cut at the end of the sample
    return True


def check_format(fmt: str) -> str:
    """``fmt`` if it is a format name or ``"auto"``, else ``InputError`` listing them."""
    if fmt == "auto" or fmt in FORMATS:
        return fmt
    raise InputError(f"unknown format {fmt!r}; one of: auto, {', '.join(FORMATS)}")


def detect(path: Path, data: bytes) -> str:
    """The format of ``data`` (the bytes of ``path``), from its content.

    Raises ``InputError`` naming the file when no format fits.
    """
    head = data[:4096]
    if head.startswith(POS_MAGIC):
        return "carstens-pos"
    if head.startswith(EST_MAGIC):
        return "est-ema"
    if head.startswith(MAT_MAGIC) or head.startswith(b"MATLAB 7.3"):
        return "hprc-mat"
    if head.startswith(HDF5_MAGIC):
        return "deeplabcut-h5"
    if is_dicom(head):
        return "dicom"
    if head.startswith(_IMAGE_MAGIC):
        return "image"
    if path.suffix.lower() == ".pos" and (b"\x00" in head or not _is_utf8(head)):
        return "carstens-pos"  # the headerless AG500 layout: nothing else to go by
    if b"\x00" in head:
        raise InputError(f"{path}: binary data of no known format; give format= "
                         f"(--format), one of {', '.join(FORMATS)}")
    if not data.strip():
        return "table"  # the table reader says it is empty
    text = decode_text(path, data)
    lines = data_lines(text, limit=20)
    if not lines:
        return "table"
    if is_dlc_csv(lines):
        return "deeplabcut"
    if is_long(lines[0][1]):
        return "getcontours"
    nonblank = [line for _, line in data_lines(text, limit=2, comments=False)]
    if is_wide(nonblank[0], nonblank[1] if len(nonblank) > 1 else None):
        return "edgetrak"
    if looks_like_table(lines):
        return "table"
    if looks_like_aaa(lines):
        from ._aaa import header_kind

        return "aaa-polar" if header_kind(lines[0][1].split("\t")) == "polar" else "aaa"
    first = lines[0][1][:60]
    raise InputError(f"{path}, line {lines[0][0]}: cannot tell the format from {first!r}; "
                     "expected x_mm,y_mm[,frame] (or x,y / X,Y / mmX,mmY / no header), or "
                     f"give format= (--format), one of {', '.join(FORMATS)}")
