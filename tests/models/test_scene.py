import mujoco

from larynx_sim.models.scene import build_sheath_only_scene


def test_sheath_only_scene_has_side_camera_and_light(paper_design):
    model = build_sheath_only_scene(paper_design).compile()
    assert model.camera("side").id >= 0 and model.nlight == 1
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # The side camera looks along +y at the bending (x-z) plane.
    assert abs(data.cam_xmat[0].reshape(3, 3)[:, 2] @ [0, 1, 0] + 1) < 1e-9


def test_a_scene_is_named_by_the_anatomy_and_the_instrument_s_slug():
    from larynx_sim.models.anatomy.phantom import build_phantom
    from larynx_sim.models.scene import build_scene

    anatomy = build_phantom("phantom-1")
    assert build_scene(anatomy, [], "angled:22.5").modelname == "phantom-1_angled22.5"
    assert build_scene(anatomy, [], "traditional").modelname == "phantom-1_traditional"
