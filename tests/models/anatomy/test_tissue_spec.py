import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_spec import build_tissue_spec
from larynx_sim.models.mjcf_defaults import ENDOSCOPE_BIT, INSTRUMENT_BIT, TISSUE_BIT

TETRA = TriangleMesh(np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]], float),
                     np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))


def test_visual_surface_never_collides_and_hulls_collide_with_instrument_and_scope():
    model = build_tissue_spec(TETRA, [TETRA, TETRA]).compile()
    visual = model.geom("visual")
    assert (visual.contype[0], visual.conaffinity[0], visual.group[0]) == (0, 0, 2)
    for name in ("hull_000", "hull_001"):
        hull = model.geom(name)
        assert (hull.contype[0], hull.conaffinity[0], hull.group[0]) == (TISSUE_BIT, INSTRUMENT_BIT | ENDOSCOPE_BIT, 3)
    assert TISSUE_BIT & (INSTRUMENT_BIT | ENDOSCOPE_BIT) == 0  # hulls never collide with one another
    assert model.mesh_vertnum[0] == 4
