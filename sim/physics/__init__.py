"""The physical mode: MuJoCo stepping the sheath and the scene.

- sheath_sim: `SheathSimulator`, the sheath alone settled at a tendon displacement
  (checked against the Swaney model);
- controller: `Controller`, rate-limited joint targets that hold a configuration q in
  a built scene, with contacts that keep the instrument out of the hulls;
- trajectory: keyframe trajectories of the six degrees of freedom (`load_trajectory`,
  shipped ones in trajectories/) and their playback (`play`).

Imports `scene`.
"""
