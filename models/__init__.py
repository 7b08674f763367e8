"""What things are: design parameters, analytic kinematics and MjSpec builders.

Nothing in this package steps a simulation. Its packages, each importing only those
before it (tests/test_layering.py):

- the foundation modules here: errors (the two exception families), units, se3,
  mjcf_defaults (MJCF default classes), run_limits (bounds on one command's work);
- files: reading input files, writing outputs atomically, caches, provenance;
- anatomy: airway surfaces, meshes, phantoms, tissue walls, the airway's axis;
- endoscope: the scope, its channel, the configuration q, which instrument;
- sheath: the design file, the sheath's mechanics and the instruments' MjSpecs;
- planning: the targets of `reach`;
- ct: CT import (volume, threshold, airway component, surface);
- collision: the wall's CoACD hulls and occupancy grid, cached;
- scene and study here, on top: the composed scene spec, and study files.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("larynx-sim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
