"""Anatomies and their meshes: the airway surfaces of a larynx and what is made from them.

- surfaces: `Anatomy` (tissue, scored surface, regions, entry pose) and `TriangleMesh`;
- loader: `load_anatomy` from a built-in phantom, a scan folder or a bare mesh;
- mesh_io: STL, OBJ and PLY in, checked;
- phantom: the built-in procedural phantoms;
- tissue_wall: the closed wall (its occupancy grid and CoACD hulls are in `collision`);
- tissue_spec: the tissue's MjSpec builder.

Imports `files` and the foundation modules.
"""
