"""Warp kernels of warp_rover, one module per physics area.

Installed as ``warp_rover.kernels``. Every module here holds only ``@wp.kernel`` and
``@wp.func`` code (and ``types``, the enums and layout constants they share with Python)
and sets ``enable_backward = False``: no gradients are needed, and the module then
compiles about twice as fast.

Parameters follow one discipline (checked by ``tests/test_kernel_discipline.py``):

- scalar settings come in one ``@wp.struct`` per kernel (``ControlParams``,
  ``ContactParams``, ``TerrainParams``, ``BodyParams``, ``PlacementParams``,
  ``RayGrid``), first, under ``# Model:``;
- arrays are grouped under comments (``# Model:``, ``# State in:``, ``# In:``,
  ``# State in/out:``, ``# Out:``); an array the kernel writes is suffixed ``_out``,
  unless it is state the kernel reads and updates in place, which sits in an ``in/out``
  group; double-buffered state comes as ``_in`` / ``_out`` pairs;
- every array a kernel only reads comes before every array it writes, so its launch
  (``warp_rover.sim.launches``, ``vehicle.placement``, ``terrain.sources.mesh``) passes
  them as ``inputs=`` and ``outputs=``.
"""
