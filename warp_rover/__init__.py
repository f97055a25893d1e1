"""warp_rover: physics-in-the-loop motion planning for a six-wheeled off-road rover."""

import warp as _wp

# Kernel-module load messages would interleave with the CLI's progress on stderr.
_wp.config.quiet = True
if hasattr(_wp, "LOG_WARNING"):
    _wp.config.log_level = _wp.LOG_WARNING

__version__ = "0.1.0"

from .scene import Scene, bundled_scene_names, load_scene  # noqa: E402
from .world import World, build_world  # noqa: E402

__all__ = ["Scene", "World", "__version__", "build_world", "bundled_scene_names", "load_scene"]
