"""The notched Nitinol sheath and the instruments' design file.

- design: `Design` (the sheath, its fiber, the traditional and angled fibers),
  `design_from_toml`, `LAB_DESIGN`;
- design_file: `load_design(path)`, a design file read and checked;
- design_checks / feasibility: what a design can do mechanically (strain, bend, bend
  radius, the channel) and the warnings of an implausible one;
- section / kinematics: the notch cross-section and the Swaney model (`SheathKinematics`);
- instrument_kinematics: the fiber tip in the world, scope and sheath together;
- sheath_spec / traditional_fiber_spec: the MjSpec builders of both instruments;
- actuation: the motors on the handle; calibration: a measured tendon-to-angle map.

Imports `endoscope`, `files` and the foundation modules.
"""
