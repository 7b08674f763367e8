"""Writing a scene spec to a model folder: `scene.xml` plus `assets/` with one OBJ per
in-memory mesh (OBJ, because MuJoCo's STL reader stops at 200k faces). The folder is
written through models.files.atomic_files.staged_folder: staged beside the target, it replaces
an earlier output folder whole, and a non-empty folder of the user's own is refused."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np

from larynx_sim.models.files.atomic_files import atomic_path, atomic_write_text, check_output_folder, staged_folder

ASSET_DIR = "assets"


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A minimal Wavefront OBJ: `v` lines [m] and 1-based `f` lines."""
    return ("".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in vertices)
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write `obj_text(vertices, faces)` to `path` atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="ascii") as handle:
        handle.write(obj_text(vertices, faces))


def _asset_file_name(mesh_name: str) -> str:
    return mesh_name.replace("/", "_") + ".obj"


def write_scene(spec: mujoco.MjSpec, out_dir: str | Path, flag: str = "--out") -> Path:
    """Compile `spec` (an invalid model writes nothing), then write `out_dir/scene.xml`
    and its mesh assets as one new folder (`flag` names out_dir in messages). Returns
    the path of scene.xml."""
    out_dir = check_output_folder(out_dir, flag)
    spec.compile()
    written = spec.copy()
    with staged_folder(out_dir, flag) as staging:
        meshes = list(written.meshes)
        if meshes:
            (staging / ASSET_DIR).mkdir()
        for mesh in meshes:
            vertices = np.asarray(mesh.uservert, dtype=float).reshape(-1, 3)
            faces = np.asarray(mesh.userface, dtype=np.int64).reshape(-1, 3)
            name = _asset_file_name(mesh.name)
            write_obj(staging / ASSET_DIR / name, vertices, faces)
            mesh.file = f"{ASSET_DIR}/{name}"
            mesh.uservert, mesh.userface = [], []
        # to_xml compiles the spec, and attached meshes keep their own spec's (empty)
        # meshdir, so their relative paths resolve against the working directory.
        with contextlib.chdir(staging):
            xml = written.to_xml()
        atomic_write_text(staging / "scene.xml", xml)
    return out_dir / "scene.xml"
