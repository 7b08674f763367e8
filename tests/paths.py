"""Where the tests find the checkout and the shared data (../shared beside it), wherever
the test module sits in the tree."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the checkout
SHARED = ROOT.parent / "shared" / "data"
SCANS = SHARED / "larynx"  # the shared airway surfaces; tests skip where absent
