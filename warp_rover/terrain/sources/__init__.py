"""Terrain sources: readers that turn DEM rasters and meshes into heightfields."""
