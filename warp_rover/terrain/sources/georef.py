"""A DEM's georeference: where its samples lie in its own coordinates, and its CRS.

Read from the file's own tags (a GeoTIFF's ModelTiepointTag 33922, ModelPixelScaleTag
33550 and GeoKeyDirectoryTag 34735) or from a ``.npy``'s JSON sidecar (``"origin":
{"upper_left_xy_m": [x, y], "crs": ...}`` with ``"cell_size_m"``; the upper-left point
is the outer corner of the first cell, as GDAL's bounds are). A 16-bit PNG has none.

:func:`crop_origin` turns it into the coordinates of a crop's south-west corner (the
scene's (0, 0)): :class:`~warp_rover.terrain.datum.HeightDatum`'s ``source_origin_m``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from ...errors import SceneError

__all__ = ["Georeference", "crop_origin", "read_georeference", "read_sidecar"]

_TIEPOINT, _PIXEL_SCALE, _GEOKEYS = 33922, 33550, 34735
_RASTER_TYPE, _GEOGRAPHIC_TYPE, _PROJECTED_TYPE = 1025, 2048, 3072
_PIXEL_IS_POINT = 2
_USER_DEFINED = 32767


@dataclass(frozen=True)
class Georeference:
    """A north-up raster's placement in its CRS.

    Attributes:
        sw_center: (x, y) of the centre of the south-west sample (last row, first
            column) in the CRS's units.
        pixel_size: (sx, sy) of one cell in the CRS's units, both > 0.
        crs: the CRS as the file names it (``"EPSG:32610"``, a description, WKT), or None.
    """

    sw_center: tuple[float, float] | None
    pixel_size: tuple[float, float] | None
    crs: str | None


def _finite_pair(v) -> tuple[float, float] | None:
    if not isinstance(v, (list, tuple)) or len(v) < 2:
        return None
    try:
        a, b = float(v[0]), float(v[1])
    except (TypeError, ValueError):
        return None
    return (a, b) if math.isfinite(a) and math.isfinite(b) else None


def _geokeys(values) -> dict[int, int]:
    """The short-valued keys of a GeoKeyDirectoryTag (those stored in the directory)."""
    v = [int(x) for x in values]
    out = {}
    for k in range(4, 4 + 4 * v[3], 4):
        key, location, _count, value = v[k : k + 4]
        if location == 0:
            out[key] = value
    return out


def _tiff_georef(path: Path, rows: int, scene_file: str, key: str) -> Georeference | None:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            tags = tif.pages[0].tags
            tie = tags.get(_TIEPOINT)
            scale = tags.get(_PIXEL_SCALE)
            keys = tags.get(_GEOKEYS)
            tie = None if tie is None else [float(x) for x in tie.value]
            scale = None if scale is None else [float(x) for x in scale.value]
            geokeys = {} if keys is None else _geokeys(keys.value)
    except Exception as exc:  # tifffile raises many types
        raise SceneError(
            scene_file, f"{key}.path", f"readable GeoTIFF tags in {path}", str(exc)
        ) from None
    crs = None
    code = geokeys.get(_PROJECTED_TYPE) or geokeys.get(_GEOGRAPHIC_TYPE)
    if code and code != _USER_DEFINED:
        crs = f"EPSG:{code}"
    sw = size = None
    if tie is not None and len(tie) >= 6 and scale is not None and len(scale) >= 2:
        i, j, x, y = tie[0], tie[1], tie[3], tie[4]
        sx, sy = scale[0], scale[1]
        # PixelIsArea (the default): raster (0, 0) is the outer corner of the first cell;
        # PixelIsPoint: it is that cell's centre.
        half = 0.0 if geokeys.get(_RASTER_TYPE) == _PIXEL_IS_POINT else 0.5
        if all(math.isfinite(v) for v in (i, j, x, y, sx, sy)) and sx > 0 and sy > 0:
            sw = (x + (half - i) * sx, y - (rows - 1 + half - j) * sy)
            size = (sx, sy)
    if sw is None and crs is None:
        return None
    return Georeference(sw, size, crs)


def read_sidecar(path: Path, scene_file: str, key: str) -> dict | None:
    """The JSON sidecar beside a ``.npy`` DEM (``path`` with a ``.json`` suffix) as a
    dict; None without one (or one that is not a JSON object).

    Raises:
        SceneError: an unreadable or malformed sidecar, naming ``key``.path.
    """
    sidecar = path.with_suffix(".json")
    if not sidecar.is_file():
        return None
    try:
        meta = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SceneError(
            scene_file, f"{key}.path", f"a readable JSON sidecar {sidecar}", str(exc)
        ) from None
    return meta if isinstance(meta, dict) else None


def _sidecar_georef(path: Path, rows: int, scene_file: str, key: str) -> Georeference | None:
    sidecar = path.with_suffix(".json")
    meta = read_sidecar(path, scene_file, key)
    if meta is None:
        return None
    origin = meta.get("origin")
    if not isinstance(origin, dict):
        return None
    crs = origin.get("crs", origin.get("crs_wkt"))
    crs = crs if isinstance(crs, str) and crs.strip() else None
    sw = size = None
    if "upper_left_xy_m" in origin:
        ul = _finite_pair(origin["upper_left_xy_m"])
        cell = meta.get("cell_size_m")
        if ul is None or not isinstance(cell, (int, float)) or not cell > 0:
            raise SceneError(
                scene_file,
                f"{key}.path",
                f'"origin": {{"upper_left_xy_m": [x, y]}} of finite numbers and a positive '
                f'"cell_size_m" in {sidecar}',
                origin["upper_left_xy_m"],
            )
        cell = float(cell)
        sw = (ul[0] + 0.5 * cell, ul[1] - (rows - 0.5) * cell)
        size = (cell, cell)
    if sw is None and crs is None:
        return None
    return Georeference(sw, size, crs)


def read_georeference(
    path: str | Path, rows: int, *, scene_file: str = "", key: str = "terrain.dem"
) -> Georeference | None:
    """The georeference of the DEM at ``path`` (``rows`` rows), or None when it has none.

    Raises:
        SceneError: unreadable tags, or a sidecar whose ``upper_left_xy_m`` is malformed.
    """
    path = Path(path)
    where = scene_file or str(path)
    ext = path.suffix.lower()
    if ext in (".tif", ".tiff"):
        return _tiff_georef(path, rows, where, key)
    if ext == ".npy":
        return _sidecar_georef(path, rows, where, key)
    return None


def crop_origin(
    geo: Georeference | None, cell: float, crop: tuple[float, float, float, float]
) -> tuple[float, float] | None:
    """The crop's south-west corner in the DEM's CRS.

    ``crop`` (x0, y0, ...) is measured from the south-west sample's centre in cells of
    ``cell`` [m] (the scene's cell size, which may differ from the file's pixel size, e.g.
    for a geographic CRS in degrees), so it is converted through cell counts.
    """
    if geo is None or geo.sw_center is None or geo.pixel_size is None:
        return None
    x0, y0 = crop[0], crop[1]
    return (
        geo.sw_center[0] + x0 / cell * geo.pixel_size[0],
        geo.sw_center[1] + y0 / cell * geo.pixel_size[1],
    )
