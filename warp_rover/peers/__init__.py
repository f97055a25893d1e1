"""Peer simulators: other engines driving the same rover, for benchmarks and cross-checks.

Each peer lives in its own module and imports its engine only when called, so warp_rover
itself never depends on them (``pip install 'warp_rover[bench]'`` brings MuJoCo).
"""
