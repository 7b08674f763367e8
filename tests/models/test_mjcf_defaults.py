import mujoco

from larynx_sim.models.mjcf_defaults import (
    COLLISION_GROUP,
    INSTRUMENT_BIT,
    TISSUE_BIT,
    VISUAL_GROUP,
    add_default_classes,
)


def test_visual_geoms_never_collide_and_collision_geoms_hit_only_tissue():
    spec = mujoco.MjSpec()
    classes = add_default_classes(spec)
    body = spec.worldbody.add_body(name="b")
    body.add_joint(type=mujoco.mjtJoint.mjJNT_FREE)
    body.add_geom(default=classes.visual, size=[0.01, 0, 0])
    body.add_geom(default=classes.collision, size=[0.01, 0, 0])
    model = spec.compile()
    assert list(model.geom_group) == [VISUAL_GROUP, COLLISION_GROUP]
    assert list(model.geom_contype) == [0, INSTRUMENT_BIT]
    assert list(model.geom_conaffinity) == [0, TISSUE_BIT]
    assert model.geom_contype[1] & model.geom_conaffinity[1] == 0  # no self-collision
    assert model.body_mass[1] > 0  # only the collision geom carries mass
