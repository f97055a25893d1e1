"""Where a terrain sits on its source map: the height datum and the crop's origin.

A scene's terrain always has its south-west corner at (0, 0), and a DEM's heights are
shifted so the crop's lowest point is z = 0 (``relative = true``). :class:`HeightDatum`
records what was shifted, so a plan can be put back on the map: a point (x, y, z) of the
scene lies at (source_origin_m[0] + x, source_origin_m[1] + y) in the source's own
coordinates, at elevation height_datum_m + z.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DATUM_KEYS", "HeightDatum"]

#: The datum keys of terrain.json, plan.json and the USD stages' customLayerData.
DATUM_KEYS = ("height_datum_m", "source_origin_m", "source_crs")


@dataclass(frozen=True)
class HeightDatum:
    """The terrain's placement on its source.

    Attributes:
        height_datum_m: elevation [m] of the scene's z = 0 in the source's heights; 0
            unless a DEM was shifted (``relative = true``).
        source_origin_m: (x, y) [m] of the scene's (0, 0), the crop's south-west corner,
            in the source's own coordinates (a DEM's projected CRS when its file or
            sidecar gives the georeference; a mesh's own frame); None when unknown.
        source_crs: the source's coordinate reference system as its file names it
            (``"EPSG:3157"``, a description or WKT); None when it says none.
    """

    height_datum_m: float = 0.0
    source_origin_m: tuple[float, float] | None = None
    source_crs: str | None = None

    def as_dict(self) -> dict:
        """The datum keys: ``height_datum_m`` always, the other two when known."""
        out: dict = {"height_datum_m": float(self.height_datum_m)}
        if self.source_origin_m is not None:
            out["source_origin_m"] = [float(v) for v in self.source_origin_m]
        if self.source_crs is not None:
            out["source_crs"] = str(self.source_crs)
        return out
