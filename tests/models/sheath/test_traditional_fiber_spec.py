import mujoco
import numpy as np
import pytest

from larynx_sim.models.endoscope.instrument_mount import InstrumentMount
from larynx_sim.models.sheath.traditional_fiber_spec import build_traditional_fiber_spec


def test_straight_fiber_tip_follows_advance_and_cannot_bend():
    model = build_traditional_fiber_spec(16e-3, InstrumentMount.for_length(16e-3)).compile()
    assert [model.joint(i).name for i in range(model.njnt)] == ["advance", "roll"]
    data = mujoco.MjData(model)
    data.qpos[:] = [5e-3, 1.0]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.site("fiber_tip").xpos, [0, 0, 21e-3], atol=1e-12)
    np.testing.assert_allclose(data.site("fiber_tip").xmat.reshape(3, 3)[:, 2], [0, 0, 1], atol=1e-12)
    pieces = [i for i in range(model.ngeom) if model.geom(i).name.startswith("fiber_collision_")]
    assert len(pieces) == 21  # 41 mm of fiber in pieces of at most 2 mm
    assert all(model.geom_size[pieces, 0] == 0.3e-3)
    assert sum(2 * model.geom_size[pieces, 1]) == pytest.approx(41e-3)
