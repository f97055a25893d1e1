"""Warp kernels of warp_rover, one module per physics area.

Installed as ``warp_rover.kernels``. Every module here holds only ``@wp.kernel`` and
``@wp.func`` code (and ``types``, the enums and layout constants they share with Python)
and sets ``enable_backward = False``: no gradients are needed, and the module then
compiles about twice as fast.
"""
