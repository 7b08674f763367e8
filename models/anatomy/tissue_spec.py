"""MjSpec builder of the tissue: one static body with two geometry roles.

`visual` is the real triangle surface, for rendering and rays, never in collision
(group 2, contype 0, conaffinity 0). `hull_NNN` are the convex pieces of the tissue
wall (group 3), which collide with the instrument and the endoscope. Names carry no
prefix; the scene attaches this spec with the prefix `tissue/`.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.mjcf_defaults import (
    COLLISION_GROUP,
    ENDOSCOPE_BIT,
    INSTRUMENT_BIT,
    TISSUE_BIT,
    VISUAL_GROUP,
    new_spec,
)

TISSUE_RGBA = [0.85, 0.55, 0.52, 1.0]
HULL_RGBA = [0.3, 0.8, 0.4, 0.35]


def add_mesh_asset(spec: mujoco.MjSpec, name: str, mesh: TriangleMesh, shell: bool = False) -> None:
    """An in-memory mesh asset (no 200k-face STL limit); `shell` for open surfaces."""
    asset = spec.add_mesh(name=name, uservert=mesh.vertices.ravel().tolist(),
                          userface=mesh.faces.ravel().tolist())
    if shell:
        asset.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL


def build_tissue_spec(surface: TriangleMesh, hulls: Sequence[TriangleMesh]) -> mujoco.MjSpec:
    """Body `tissue` welded to the world, holding the visual surface and the hulls [m]."""
    spec = new_spec("tissue")
    body = spec.worldbody.add_body(name="tissue")
    add_mesh_asset(spec, "visual", surface, shell=True)
    body.add_geom(name="visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="visual", contype=0,
                  conaffinity=0, group=VISUAL_GROUP, rgba=TISSUE_RGBA, density=0.0)
    for i, hull in enumerate(hulls):
        name = f"hull_{i:03d}"
        add_mesh_asset(spec, name, hull)
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, contype=TISSUE_BIT,
                      conaffinity=INSTRUMENT_BIT | ENDOSCOPE_BIT, group=COLLISION_GROUP, rgba=HULL_RGBA, density=0.0)
    return spec
