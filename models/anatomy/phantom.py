"""Built-in procedural larynx phantoms: the airway surface of an adult larynx, in metres.

Two sizes: ``phantom-1`` (adult male) and ``phantom-2`` (adult female, smaller). Each is
one open tube (no caps) from the subglottis up to the laryngeal inlet, with the true vocal
folds and their glottic slit, the ventricles (lateral pouches between the folds) and the
false folds. Face normals point into the lumen (towards the air).

Frame: z superior, the airway axis is the z axis, x lateral (patient's left), y anterior.
The origin is on the axis at the level of the true-fold free edges. The endoscope enters
from above: `entry_point` on the axis above the vestibule, `entry_direction` = -z.

Construction: the wall is a graph r(z, angle) over a cylinder; each level's cross-section
is a superellipse (lateral half-width a(z), anterior and posterior half-lengths b(z), an
exponent that makes the glottis a rounded triangle, pointed anteriorly). Every cross-section
is star-shaped about the axis and r > 0, so the surface cannot cross itself. Levels are
spaced evenly along the arc length of the lateral profile, so steep fold surfaces get as
many rows as gentle walls. 38,400 faces, each labelled with a region (a horizontal band).

Dimensions (p1 / p2) and the published adult ranges they sit in:
- glottic length (anterior commissure to posterior glottis) 16 / 12 mm: adult vocal fold
  length 15-20 mm in men, 9-13 mm in women (Sundberg 1987, The Science of the Singing
  Voice).
- glottic width (widest gap, folds slightly abducted) 8 / 7 mm, glottic area about
  92 / 61 mm^2: glottic width in tidal breathing 5.7 mm (expiration) to 10.1 mm
  (inspiration), glottic area 70-126 mm^2 (Brancatisano, Collett & Engel 1983, J Appl
  Physiol 54:1269, 12 adults, bronchoscopy).
- subglottic / tracheal diameter 18 / 15 mm, circular: tracheal air column 13-25 mm
  coronal and 13-27 mm sagittal in men, 10-21 and 10-23 mm in women (Breatnach, Abbott &
  Fraser 1984, AJR 142:903, 808 radiographs).
- ventricle height (vertical extent of the recess beyond the false-fold edge) about
  4.3 / 3.6 mm: about 3 mm at rest to about 5 mm in phonation, length about 14 mm, in
  profile radiographs of 41 young men ("Shape and shift of the laryngeal ventricle during
  phonation", Acta Oto-Laryngol 1967, pp. 479-488, doi:10.3109/00016486709128782).
- false-fold edge 5.5 / 4.5 mm above the true-fold edge: the ventricle height above plus
  the rounded fold edges; no direct published range was found, so tests accept 3-8 mm.
- total area 26.4 / 19.4 cm^2: the scored airway surfaces of the three excised larynges
  (micro-CT, Bailly et al. 2018) used by Chan et al. 2021 span 15.5-28.8 cm^2 (measured on
  those meshes).
Design choices, not from the literature: false-fold gap 11 / 9.5 mm and the entry point
26 / 24 mm above the true folds, so that a 5.38 mm endoscope advanced 0-20 mm keeps its axis
more than 4 mm from the wall and its camera (3-50 mm range) sees the folds; ventricle
lateral width 21 / 17.5 mm (pouches about 5 / 4 mm deep beyond the false-fold edge);
laryngeal inlet size; tube length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.anatomy.surfaces import REGION_NAMES, Anatomy, TriangleMesh
from larynx_sim.models.errors import ParameterError

PHANTOM_NAMES = ("phantom-1", "phantom-2")

N_ANGLES = 160  # vertices around the axis (a multiple of 4: 0 and 90 deg are columns)
N_LEVELS = 121  # vertex rows along the axis; faces = 2 (N_LEVELS - 1) N_ANGLES
_M_PER_MM = 1e-3


@dataclass(frozen=True)
class _Size:
    """Key dimensions of one phantom [mm]; z relative to the true-fold free edge."""

    glottis_length: float  # anterior commissure to posterior glottis
    glottis_width: float  # widest glottic gap (lateral)
    false_fold_gap: float  # lateral gap between the false-fold edges
    ventricle_width: float  # lateral wall-to-wall width at the ventricles
    subglottis_diameter: float  # circular subglottis / upper trachea
    inlet_width: float  # lateral width at the top of the tube
    inlet_anterior: float  # anterior half-length at the top
    inlet_posterior: float  # posterior half-length at the top
    false_fold_z: float  # false-fold edge above the true-fold edge
    entry_z: float  # endoscope entry point above the true-fold edge
    top_z: float  # top of the tube
    bottom_z: float  # bottom of the tube (negative)
    inferior_fold_height: float  # true-fold medial/inferior surface, below the edge
    false_fold_height: float  # false-fold medial/upper surface, above the edge


_SIZES = {
    "phantom-1": _Size(16.0, 8.0, 11.0, 21.0, 18.0, 19.0, 12.5, 9.5,
                       5.5, 26.0, 30.0, -15.0, 5.0, 3.5),
    "phantom-2": _Size(12.0, 7.0, 9.5, 17.5, 15.0, 16.0, 10.5, 8.0,
                       4.5, 24.0, 28.0, -13.0, 4.0, 3.0),
}


def _pchip(knots: list[tuple[float, float]], z: np.ndarray) -> np.ndarray:
    """Monotone C1 cubic through (z, value) knots (Fritsch-Carlson); flat at the ends.

    Between knots the curve never overshoots, so extrema sit exactly at the knots.
    """
    kz = np.array([k[0] for k in knots])
    kv = np.array([k[1] for k in knots])
    h, sec = np.diff(kz), np.diff(kv) / np.diff(kz)
    slope = np.zeros_like(kv)  # zero at the ends and at local extrema
    k = np.flatnonzero(sec[:-1] * sec[1:] > 0)  # interior knots on a monotone stretch
    w1, w2 = 2 * h[k + 1] + h[k], h[k + 1] + 2 * h[k]
    slope[k + 1] = (w1 + w2) / (w1 / sec[k] + w2 / sec[k + 1])
    i = np.clip(np.searchsorted(kz, z, side="right") - 1, 0, len(kz) - 2)
    t = np.clip((z - kz[i]) / h[i], 0.0, 1.0)
    h00, h10 = (1 + 2 * t) * (1 - t) ** 2, t * (1 - t) ** 2
    h01, h11 = t**2 * (3 - 2 * t), t**2 * (t - 1)
    return h00 * kv[i] + h10 * h[i] * slope[i] + h01 * kv[i + 1] + h11 * h[i] * slope[i + 1]


def _profiles(s: _Size, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lateral half-width a, anterior and posterior half-lengths at levels z [mm]."""
    zf, r_sub = s.false_fold_z, 0.5 * s.subglottis_diameter
    z_sub = 0.75 * s.bottom_z  # the subglottis is round below this level
    a = _pchip([
        (s.bottom_z, r_sub), (z_sub, r_sub),
        (0.0, 0.5 * s.glottis_width),  # true-fold free edge
        (0.45 * zf, 0.5 * s.ventricle_width), (0.65 * zf, 0.5 * s.ventricle_width),
        (zf, 0.5 * s.false_fold_gap),  # false-fold free edge
        (zf + s.false_fold_height,  # upper surface of the false fold
         0.5 * s.false_fold_gap + 0.2 * (s.inlet_width - s.false_fold_gap)),
        (s.top_z, 0.5 * s.inlet_width),
    ], z)
    ant, post = 0.55 * s.glottis_length, 0.45 * s.glottis_length
    b_ant = _pchip([(s.bottom_z, r_sub), (z_sub, r_sub), (0.0, ant), (zf, ant),
                    (s.top_z, s.inlet_anterior)], z)
    b_post = _pchip([(s.bottom_z, r_sub), (z_sub, r_sub), (0.0, post), (zf, post),
                     (s.top_z, s.inlet_posterior)], z)
    return a, b_ant, b_post


def _radius(s: _Size, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Wall distance from the axis [mm] at levels z (n, 1) and angles theta (1, m)."""
    a, b_ant, b_post = _profiles(s, z)
    sin, cos = np.sin(theta), np.cos(theta)
    b = np.where(sin >= 0.0, b_ant, b_post)
    # Near the glottis the exponent drops anteriorly (pointed commissure) and rises
    # posteriorly (broad interarytenoid end): a rounded triangular slit.
    p = 2.0 - 0.9 * np.exp(-((z / 1.5) ** 2)) * sin
    return (np.abs(cos / a) ** p + np.abs(sin / b) ** p) ** (-1.0 / p)


def _levels(s: _Size) -> np.ndarray:
    """N_LEVELS heights [mm], evenly spaced along the arc length of the wall profiles."""
    z = np.linspace(s.bottom_z, s.top_z, 6001)
    a, b_ant, _ = _profiles(s, z)
    step = np.sqrt(np.diff(z) ** 2 + np.diff(a) ** 2 + np.diff(b_ant) ** 2)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    return np.interp(np.linspace(0.0, arc[-1], N_LEVELS), arc, z)


def _band_edges(s: _Size) -> np.ndarray:
    """Region boundaries [mm], bottom to top; band k gets label `_REGION_OF_BAND[k]`."""
    z = np.linspace(0.0, 0.45 * s.false_fold_z, 2001)
    a, _, _ = _profiles(s, z)
    # The ventricle starts where the upper fold surface passes the false-fold edge.
    z_mouth = z[np.argmax(a >= 0.5 * s.false_fold_gap)]
    return np.array([-s.inferior_fold_height, 0.0, z_mouth, s.false_fold_z,
                     s.false_fold_z + s.false_fold_height])


_REGION_OF_BAND = np.array([REGION_NAMES.index(n) for n in (
    "subglottis", "vocal_folds_inferior", "vocal_folds_superior", "ventricles",
    "false_folds", "supraglottis")], dtype=np.int8)


def _grid_faces(n_rows: int, n_cols: int) -> np.ndarray:
    """Two triangles per grid cell, wound so normals point towards the axis."""
    i, j = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols), indexing="ij")
    v00 = i * n_cols + j
    v01 = i * n_cols + (j + 1) % n_cols
    v10 = v00 + n_cols
    v11 = v01 + n_cols
    first = np.stack([v00, v10, v11], axis=-1).reshape(-1, 3)
    second = np.stack([v00, v11, v01], axis=-1).reshape(-1, 3)
    # Interleave so face 2k and 2k+1 share a cell, cells in row-major order.
    return np.stack([first, second], axis=1).reshape(-1, 3).astype(np.int64)


def build_phantom(name: str) -> Anatomy:
    """The built-in phantom `name` (one of PHANTOM_NAMES), all lengths in metres."""
    if not isinstance(name, str) or name not in PHANTOM_NAMES:
        raise ParameterError(
            f"unknown phantom {name!r}: allowed names are {', '.join(PHANTOM_NAMES)}"
        )
    s = _SIZES[name]
    z = _levels(s)
    theta = 2.0 * np.pi * np.arange(N_ANGLES) / N_ANGLES
    r = _radius(s, z[:, None], theta[None, :])
    verts_mm = np.stack([r * np.cos(theta), r * np.sin(theta),
                         np.broadcast_to(z[:, None], r.shape)], axis=-1).reshape(-1, 3)
    faces = _grid_faces(len(z), N_ANGLES)

    z_mid = 0.5 * (z[:-1] + z[1:])  # one label per row of cells, two faces per cell
    band = np.searchsorted(_band_edges(s), z_mid, side="right")
    regions = np.repeat(_REGION_OF_BAND[band], 2 * N_ANGLES).astype(np.int8)

    mesh = TriangleMesh(vertices=verts_mm * _M_PER_MM, faces=faces)
    return Anatomy(
        name=name,
        tissue=mesh,
        scored=mesh,
        entry_point=np.array([0.0, 0.0, s.entry_z * _M_PER_MM]),
        entry_direction=np.array([0.0, 0.0, -1.0]),
        scored_regions=regions,
        start_configuration=np.zeros(6),
        fiducials=_fiducials(s, z, mesh.vertices),
        source="built-in",
    )


def _fiducials(s: _Size, z: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Four wall vertices [m] at different heights and angles (the phantom's divots)."""
    targets = [  # (height [mm], angle [deg])
        (s.entry_z - 4.0, 90.0),  # anterior inlet
        (s.false_fold_z + 8.0, 0.0),  # left vestibule
        (s.false_fold_z + 4.0, 225.0),  # right posterior vestibule
        (0.6 * s.bottom_z, 180.0),  # right subglottis
    ]
    rows = [int(np.argmin(np.abs(z - h))) for h, _ in targets]
    cols = [int(round(deg / 360.0 * N_ANGLES)) % N_ANGLES for _, deg in targets]
    return np.array([vertices[i * N_ANGLES + j] for i, j in zip(rows, cols)])
