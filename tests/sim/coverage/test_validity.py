"""The protocols' validity tests (sim.coverage.validity) on hand-made tissue."""

import math

import numpy as np
import trimesh

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.collision.tissue_volume import build_tissue_volume
from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.sheath.design import LAB_DESIGN
from larynx_sim.models.sheath.instrument_kinematics import InstrumentChain
from larynx_sim.sim.coverage.validity import REASONS, VALID, Validity
from larynx_sim.sim.scene.rays import EmbreeRayEngine

MM = 1e-3
DESIGN = EndoscopeDesign()
FACE = DESIGN.bending_length + DESIGN.tip_length  # the tip face's distance from the base, straight [m]


def block(centre_mm, half_mm) -> TriangleMesh:
    box = trimesh.creation.box(extents=2 * np.asarray(half_mm, float))
    box.apply_translation(centre_mm)
    return TriangleMesh(np.asarray(box.vertices) * MM, np.asarray(box.faces, dtype=np.int64))


def validity_with(tissue: TriangleMesh, bounds_tissue: TriangleMesh | None = None) -> Validity:
    """The scope's base at the origin looking along +z; tissue as given."""
    bounds_tissue = bounds_tissue or tissue
    merged = TriangleMesh(np.concatenate([tissue.vertices, bounds_tissue.vertices]),
                          np.concatenate([tissue.faces, bounds_tissue.faces + len(tissue.vertices)]))
    return Validity(EndoscopeKinematics(np.eye(4), DESIGN), InstrumentChain(LAB_DESIGN), 0.55e-3,
                       build_tissue_volume(tissue, 0.1 * MM), EmbreeRayEngine(merged))


# Far-off specks that make the bounds large: (-60, -60, -10) .. (60, 60, 120) mm.
SPECKS = TriangleMesh(np.array([[-60, -60, -10], [-59.9, -60, -10], [-60, -59.9, -10],
                                [60, 60, 120], [59.9, 60, 120], [60, 59.9, 120]], float) * MM,
                      np.array([[0, 1, 2], [3, 4, 5]]))


def q_of(advance_mm=0.0, fiber_mm=-12.0, tendon_mm=0.0, curvature=0.0, roll=0.0, fiber_roll=0.0):
    return np.array([[curvature, roll, advance_mm * MM, tendon_mm * MM, fiber_roll, fiber_mm * MM]])


def test_scope_body_in_tissue_is_a_collision_and_retracted_it_is_free():
    """A slab beside the scope 10 mm behind its tip face: the scope's own rings find it."""
    slab = block([2.5 + 1.0, 0, FACE / MM - 10], [1.0, 6, 2])  # x 2.5-4.5 mm: the scope's side is at 2.69
    validity = validity_with(slab, SPECKS)
    code, _ = validity.reasons(q_of())
    assert REASONS[code[0]] == "collision"
    clear = validity_with(block([6.0, 0, FACE / MM - 10], [1.0, 6, 2]), SPECKS)
    assert clear.reasons(q_of())[0][0] == VALID


def test_sheath_into_tissue_is_a_collision():
    """A block beside the sheath's path, off the camera's line to the tip: the sheath's
    rings (surface 0.7-1.8 mm off the scope axis in y) reach into it."""
    side = block([0, 2.3, FACE / MM + 6], [1.0, 0.7, 1.0])  # y 1.6-3.0 mm, 5-7 mm ahead of the tip face
    validity = validity_with(side, SPECKS)
    assert validity.reasons(q_of(fiber_mm=-12))[0][0] == VALID  # 3 mm out: short of the block
    assert REASONS[validity.reasons(q_of(fiber_mm=-6))[0][0]] == "collision"  # 9 mm out: through it
    behind = block([0, 0, FACE / MM + 20], [6, 6, 0.5])
    assert REASONS[validity_with(behind, SPECKS).reasons(q_of(fiber_mm=10))[0][0]] == "hidden"  # seen through


def test_view_is_checked_before_anything_else():
    validity = validity_with(block([30, 30, 60], [1, 1, 1]), SPECKS)
    assert validity.reasons(q_of(fiber_mm=-12.0))[0][0] == VALID  # 3 mm out: 39.8 deg off the camera axis
    assert REASONS[validity.reasons(q_of(fiber_mm=-13.0))[0][0]] == "out_of_view"  # 2 mm out: 51 deg
    # full tendon with the sheath all out: the tip swings out of the 42.5 deg cone
    code, poses = validity.reasons(q_of(fiber_mm=0.0, tendon_mm=1.9))
    v = poses.tip[0, :3, 3] - poses.camera[0, :3, 3]
    angle = math.degrees(math.acos(v @ poses.camera[0, :3, 2] / np.linalg.norm(v)))
    assert angle > 42.5 and REASONS[code[0]] == "out_of_view"


def test_tip_outside_the_bounds_is_rejected_last():
    """Bounds from specks whose top lies 2 mm past the tip face: a tip 3 mm out is out of
    bounds, and only that is wrong with it."""
    top = FACE / MM + 2
    specks = TriangleMesh(np.array([[-60, -60, -10], [-59.9, -60, -10], [-60, -59.9, -10],
                                    [60, 60, top], [59.9, 60, top], [60, 59.9, top]], float) * MM,
                          np.array([[0, 1, 2], [3, 4, 5]]))
    validity = validity_with(block([40, 40, 0], [1, 1, 1]), specks)
    assert REASONS[validity.reasons(q_of(fiber_mm=-12.0))[0][0]] == "out_of_bounds"
    assert validity.reasons(q_of(fiber_mm=-13.5, advance_mm=0.0))[0][0] == 0  # out of view wins


def test_strict_has_the_cameras_near_limit_and_no_point_test():
    far_block = block([30, 30, 60], [1, 1, 1])
    lab = validity_with(far_block, SPECKS)
    near = 4.5 * MM  # larger than the 3 mm of the design, so that straight tips 3-4 mm out cross it
    strict = Validity(lab.endoscope, lab.instrument, 0.55e-3, None, lab.surface, None, near=near)
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-40, 40, 4000), rng.uniform(-1.7, 1.7, 4000), rng.uniform(0, 0.02, 4000),
                         rng.uniform(0, 1.9e-3, 4000), rng.uniform(-6.3, 6.3, 4000), rng.uniform(-12e-3, -9e-3, 4000)])
    lab_code, poses = lab.reasons(q)
    strict_code, _ = strict.reasons(q)
    dist = np.linalg.norm(poses.tip[:, :3, 3] - poses.camera[:, :3, 3], axis=1)
    close = (lab_code == VALID) & (dist < near)
    assert close.sum() >= 5
    assert np.all(strict_code[close] == REASONS.index("out_of_view"))
    assert np.array_equal(strict_code[~close] == VALID, lab_code[~close] == VALID)
