import tomllib

import numpy as np
import pytest

from larynx_sim.models.anatomy.loader import load_anatomy
from larynx_sim.models.anatomy.mesh_io import load_mesh
from larynx_sim.models.anatomy.surface_distance import SurfaceDistance, area_samples
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.ct.anatomy_folder import ImportParams, import_airway, write_anatomy_folder
from larynx_sim.models.errors import ParameterError
from tests.models.ct.ct_volumes import SHARED_CT, SHARED_LABEL, neck_voxels, shared_ct_crop, write_image
from tests.paths import SCANS


def test_a_synthetic_neck_becomes_a_folder_every_command_reads(tmp_path):
    scan = write_image(tmp_path / "neck.nrrd", neck_voxels(shape=(60, 48, 48)))
    imported = import_airway(scan, ImportParams(crop_below_mm=10, crop_above_mm=10))
    (tmp_path / "out").mkdir()
    write_anatomy_folder(tmp_path / "out", "neck", imported)
    anatomy = load_anatomy(str(tmp_path / "out"))
    table = tomllib.loads((tmp_path / "out" / "anatomy.toml").read_text(encoding="utf-8"))
    assert table["source"]["sha256"] == imported.source["sha256"] and table["source"]["kind"] == "nrrd"
    assert -1000 < table["source"]["threshold_hu"] < 40 and "versions" in table["source"]
    assert len(table["airway"]["centerline_mm"]) == len(imported.axis.points)
    # the tube's radius is 6 voxels of 0.5 mm: 3 mm, a section of 28 mm2; the wall lies on it
    assert 20.0 <= table["airway"]["glottis_area_mm2"] <= 32.0
    radius = np.hypot(*(imported.wall.vertices[:, :2] - imported.wall.vertices[:, :2].mean(axis=0)).T) * 1e3
    assert 2.4 < np.median(radius) < 3.6
    # the scored region is 20 mm of the 60 mm tube, the entry point inside the airway's bounds
    assert 0.25 < anatomy.scored.face_areas.sum() / imported.wall.face_areas.sum() < 0.45
    lo, hi = anatomy.tissue.bounds
    assert np.all(anatomy.entry_point >= lo) and np.all(anatomy.entry_point <= hi)


def test_bad_parameters_are_refused_before_reading():
    for kwargs, match in (({"threshold_hu": 5000}, "--threshold-hu"), ({"edge_mm": 0.01}, "--edge-mm"),
                          ({"crop_below_mm": 0.0}, "--crop-below-mm"),
                          ({"label": "x.nrrd", "threshold_hu": -500}, "exclude each other")):
        with pytest.raises(ParameterError, match=match):
            ImportParams(**kwargs)


def _distances(mine, lab_cropped, lab_tissue, ct_box):
    """Lab crop -> mine over the CT's voxel box (the crop box's faces outside it are not airway); mine inside the
    lab crop's extent -> the lab's tissue.stl. Means and p95 [mm]."""
    pc, wc = area_samples(lab_cropped, 1.2e-3)
    keep = np.all((pc >= ct_box[0]) & (pc <= ct_box[1]), axis=1)
    d1 = SurfaceDistance(mine).distances(pc[keep]) * 1e3
    pm, wm = area_samples(mine, 1.2e-3)
    lo, hi = lab_cropped.bounds
    inside = np.all((pm >= lo) & (pm <= hi), axis=1)
    d2 = SurfaceDistance(lab_tissue).distances(pm[inside]) * 1e3
    return np.average(d1, weights=wc[keep]), np.percentile(d1, 95), np.average(d2, weights=wm[inside])


@pytest.mark.skipif(not (SHARED_CT.is_file() and (SCANS / "TCGA-BA-4074").is_dir()), reason="needs ../shared/data")
def test_the_shared_ct_crop_lies_on_the_lab_surface(tmp_path):
    from larynx_sim.models.ct.volume import read_ct

    scan = shared_ct_crop(tmp_path / "crop.nrrd")
    ct = read_ct(scan)
    box = ct.index_to_ras(np.array([[0, 0, 0], np.array(ct.shape_ijk) - 1])) * 1e-3
    box = np.array([box.min(axis=0), box.max(axis=0)])
    lab_cropped = load_mesh(SCANS / "TCGA-BA-4074" / "tissue_cropped.stl", "mm")
    lab_tissue = load_mesh(SCANS / "TCGA-BA-4074" / "tissue.stl", "mm")
    # only its faces near the lab crop (the neck's outside and the crop box lie farther than any wall we measure)
    centres = lab_tissue.vertices[lab_tissue.faces].mean(axis=1)
    near = np.all((centres >= lab_cropped.bounds[0] - 3e-3) & (centres <= lab_cropped.bounds[1] + 3e-3), axis=1)
    lab_tissue = TriangleMesh(lab_tissue.vertices, lab_tissue.faces[near])
    from_ct = import_airway(scan)
    mean, p95, back = _distances(from_ct.wall, lab_cropped, lab_tissue, box)
    assert mean <= 0.35 and p95 <= 1.0 and back <= 0.35, (mean, p95, back)
    # the label map of the same grid, cropped alike
    label = shared_ct_crop(tmp_path / "label.nrrd", source=SHARED_LABEL)
    from_label = import_airway(scan, ImportParams(label=str(label)))
    mean, p95, back = _distances(from_label.wall, lab_cropped, lab_tissue, box)
    assert mean <= 0.15 and back <= 0.15, (mean, back)
