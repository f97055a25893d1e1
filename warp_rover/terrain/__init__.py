"""Terrain: the height model (``heightfield``, ``interp``, ``surface``, ``sources``) and
the particle terrain built on it (``model``), with its numpy twin (``reference``)."""

from .heightfield import HeightField
from .model import TerrainModel, build_terrain, covering_error, neighbor_offsets, rest_lengths
from .surface import build_heightfield

__all__ = [
    "HeightField",
    "TerrainModel",
    "build_heightfield",
    "build_terrain",
    "covering_error",
    "neighbor_offsets",
    "rest_lengths",
]
