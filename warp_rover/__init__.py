"""warp_rover: physics-in-the-loop motion planning for a six-wheeled off-road rover.

The public API: :func:`load_scene` / :class:`Scene` (validated scene files),
:class:`World` / :func:`build_world` (a scene's models and its batched simulator). The
world and everything below it import Warp, so they load on first use: importing the
package (or running ``warp-rover --help``) does not start Warp.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__version__ = "0.1.0"

from .scene import Scene, bundled_scene_names, load_scene

if TYPE_CHECKING:
    from .world import World, build_world

__all__ = ["Scene", "World", "__version__", "build_world", "bundled_scene_names", "load_scene"]


def __getattr__(name: str):
    if name in ("World", "build_world"):
        from . import world

        return getattr(world, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
