"""The solids the collision checks use, computed from an anatomy's closed wall and cached.

- convex_decomposition: `decompose`, the wall's CoACD convex hulls (MuJoCo's tissue
  geoms), in a child process Ctrl-C ends at once, cached with checksums;
- tissue_volume: `TissueVolume`, the wall's occupancy grid (inside-the-tissue tests of the
  lab's surface points), cached.

Imports `anatomy`, `files` and the foundation modules.
"""
