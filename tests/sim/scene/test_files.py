import mujoco
import pytest

from larynx_sim.models.errors import InputFileError
from larynx_sim.models.files.atomic_files import RUN_MARKER
from larynx_sim.models.scene import build_sheath_only_scene
from larynx_sim.sim.scene.files import write_scene


def test_written_scene_reloads_without_warnings(tmp_path, capfd, paper_design):
    path = write_scene(build_sheath_only_scene(paper_design), tmp_path / "out")
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=100)
    assert all(w.number == 0 for w in data.warning)
    out, err = capfd.readouterr()
    assert "WARNING" not in (out + err).upper()
    assert model.njnt == 10 and model.key("home").id == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted([RUN_MARKER, "scene.xml"])


def test_invalid_model_writes_nothing(tmp_path, paper_design):
    spec = build_sheath_only_scene(paper_design)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="no_such_mesh")
    with pytest.raises(Exception):
        write_scene(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_out_must_be_a_folder(tmp_path, paper_design):
    target = tmp_path / "file"
    target.write_text("x", encoding="utf-8")
    with pytest.raises(InputFileError, match="--out '.*file' exists and is not a folder"):
        write_scene(build_sheath_only_scene(paper_design), target)
    with pytest.raises(InputFileError, match="--out '.*file/sub' cannot be created"):
        write_scene(build_sheath_only_scene(paper_design), target / "sub")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def _small_tissue_spec():
    import numpy as np

    from larynx_sim.models.anatomy.surfaces import TriangleMesh
    from larynx_sim.models.anatomy.tissue_spec import build_tissue_spec

    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float) * 1e-2
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return build_tissue_spec(TriangleMesh(vertices, faces), [])


def test_a_second_build_replaces_the_folder_whole(tmp_path, paper_design):
    out = tmp_path / "scene"
    write_scene(_small_tissue_spec(), out)
    assert (out / "assets").is_dir()
    write_scene(build_sheath_only_scene(paper_design), out)
    assert sorted(p.name for p in out.iterdir()) == sorted([RUN_MARKER, "scene.xml"])  # no stale assets/
    assert mujoco.MjModel.from_xml_path(str(out / "scene.xml")).nmesh == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]


def test_a_folder_of_the_users_is_refused_untouched(tmp_path, paper_design):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(InputFileError, match="did not write and it is not empty"):
        write_scene(build_sheath_only_scene(paper_design), out)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_tissue_over_200k_faces_goes_in_and_out_as_obj(tmp_path):
    """MuJoCo's STL reader stops at 200k faces: in-memory vertices in, OBJ assets out."""
    import numpy as np

    from larynx_sim.models.anatomy.surfaces import TriangleMesh
    from larynx_sim.models.anatomy.tissue_spec import build_tissue_spec

    n_around, n_along = 350, 301  # an open tube of 2 * 350 * 300 = 210,000 faces
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, 0.04, n_along)
    vertices = np.stack([0.008 * np.cos(theta)[None, :].repeat(n_along, 0),
                         0.008 * np.sin(theta)[None, :].repeat(n_along, 0),
                         z[:, None].repeat(n_around, 1)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_along - 1), np.arange(n_around), indexing="ij")
    a, b = i * n_around + j, i * n_around + (j + 1) % n_around
    c, d = a + n_around, b + n_around
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    assert len(faces) > 200_000
    path = write_scene(build_tissue_spec(TriangleMesh(vertices, faces), []), tmp_path / "big")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.mesh_facenum[0] == len(faces)
