"""Outputs: atomic file writes (``atomic``), the JSON documents of DESIGN.md
(``documents``), USD stages (``usd``) and plots (``plot``, needs matplotlib)."""

from .atomic import atomic_path, write_json, write_npy

__all__ = ["atomic_path", "write_json", "write_npy"]
