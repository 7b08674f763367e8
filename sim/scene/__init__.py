"""From a scene description to a compiled MuJoCo scene, and what every other package
asks of that scene.

- builder: `SceneDescription` (anatomy, instrument, design, endoscope) and `build(...)`
  -> `BuiltScene` (spec, model, anatomy, hulls, tissue volume, configurator);
  `load_scene_anatomy` loads only the anatomy;
- configuration: `SceneConfigurator`, q -> joint positions, tip and camera poses,
  counted contacts; `configuration_box`;
- rays: first-hit ray engines on the tissue (`make_ray_engine`: Embree or
  `mj_multiRay`) and camera visibility (`visible_from`);
- files: `write_scene(spec, DIR)`, `scene.xml` plus `assets/`.

Imports only `models`.
"""
