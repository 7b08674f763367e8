"""The design-review page's file name and limits, in a module of their own so that the
command line can name them without importing plotly (as models/planning/reach_params.py does for
MuJoCo)."""

REPORT_FILE = "report.html"  # DIR/report.html of a results folder
MAX_FACES = 20_000  # per anatomy on the page: the WebGL view of 38,400 faces opened 0.5 s slower
MAX_FACES_RANGE = (1_000, 1_000_000)
MAX_DRAWN_POSES = 1_000  # tip poses drawn as arrows (about 0.8 KB each on the page); more are thinned
