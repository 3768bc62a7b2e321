"""Readers for the contour and articulography files speech labs have.

:func:`read_contours` reads any supported file into ``{frame name: (N, 2) mm}``, and
:func:`read_frames` the same frames with their times (:class:`Frames`);
:func:`read_sensors` reads an EMA recording into a :class:`SensorRecording`;
:func:`write_contours_csv` writes contours as our ``x_mm,y_mm,frame[,time_s]`` CSV.  The
format is told by the file's content (:func:`detect`); :data:`FORMATS` lists them.  One
private module per format family: ``_table`` (point tables), ``_getcontours`` (GetContours
long and EdgeTrak wide), ``_aaa`` (AAA spline exports), ``_deeplabcut`` (CSV and HDF5),
``_ema`` (Carstens ``.pos``, EST ``.ema``, HPRC ``.mat``), ``_dicom`` (DICOM images,
digitised).
"""

from ._api import (
    MIN_LIKELIHOOD as MIN_LIKELIHOOD,
    Frames as Frames,
    contours_csv_text as contours_csv_text,
    read_contours as read_contours,
    read_frames as read_frames,
    read_sensors as read_sensors,
    write_contours_csv as write_contours_csv,
)
from ._detect import EMA_FORMATS as EMA_FORMATS, FORMATS as FORMATS, detect as detect
from ._ema import SensorRecording as SensorRecording

__all__ = [
    "EMA_FORMATS",
    "FORMATS",
    "Frames",
    "MIN_LIKELIHOOD",
    "SensorRecording",
    "contours_csv_text",
    "detect",
    "read_contours",
    "read_frames",
    "read_sensors",
    "write_contours_csv",
]
