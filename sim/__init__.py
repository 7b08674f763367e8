"""Running the models in MuJoCo, by capability; each package's own docstring says what
it offers.

Packages, each importing only those before it (tests/test_layering.py):

- scene: a scene description -> the compiled MuJoCo scene, its configuration query,
  its ray engines, and its files (`scene.xml` plus assets);
- physics: the sheath alone, the rate-limited controller, keyframe trajectories;
- render: the offscreen renderer, scene pictures, coverage pictures, videos, photos;
- review: the design-review page of a results folder, and its headless-browser check;
- coverage: the main job (sampling, validity, laser and camera passes, the run,
  batches, the output folder) and the phantom experiment;
- planning: target planning (`reach`);
- studies: design studies (`sweep`, `optimize`);
- bench: the benchmarks of `larynx-sim bench`;
- cli: the command line, on top; nothing imports it.
"""
