"""warp_rover: physics-in-the-loop motion planning for a six-wheeled off-road rover."""

__version__ = "0.1.0"
