"""Pictures: everything that draws with MuJoCo's offscreen renderer.

- offscreen: `Offscreen`, the one `mujoco.Renderer` of larynx-sim, and the image-size
  check; `RenderError` where no GL context can be made;
- render_model / scene_renderer: `SceneRenderer`, the endoscope's view or a cut-open
  outside view of a built scene, with the beam and the covered tissue;
- coverage_picture: the PNG of a coverage map;
- video: MP4 (PyAV, H.264) and PNG stills, written atomically;
- sheath_photo: a side-on picture of the sheath alone, as in the bench photos.

Imports `scene` and `physics`.
"""
