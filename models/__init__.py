"""What things are: design parameters, analytic kinematics and MjSpec builders.

Nothing in this package steps a simulation.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("larynx-sim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
