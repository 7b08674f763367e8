"""Tissue maps made small enough for the design-review page.

Each face of a coverage map gets a state: 0 unreached, 1 reached by the laser only,
2 reached and seen (covered under the run's protocol). A scan of hundreds of thousands
of faces is reduced by vertex clustering: vertices are snapped to a cubic grid, those in
one cell merge into their mean, faces that collapse are dropped, and faces that land on
the same three cells become one. The cell is the largest (by bisection) that keeps the
face count within the budget. Each kept face takes the highest state of the faces merged
into it and of the collapsed faces on its cells, so a small covered patch stays visible. Deterministic; numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.errors import ParameterError

UNREACHED, REACHED_ONLY, REACHED_AND_SEEN = 0, 1, 2
STATE_NAMES = ("unreached", "reached only", "reached and seen")
_BISECTIONS = 24  # halvings of the cell-size interval: a cell within ~1e-7 of the largest that fits


@dataclass(frozen=True)
class PageMesh:
    """A mesh for the page: vertices (V, 3) [m], faces (F, 3), states (R, F) uint8, one
    row per run, and how many faces the original had."""

    vertices: np.ndarray
    faces: np.ndarray
    states: np.ndarray
    original_faces: int

    @property
    def decimated(self) -> bool:
        return len(self.faces) < self.original_faces

    def reached(self, row: int) -> tuple[np.ndarray, np.ndarray]:
        """The faces (n, 3) reached in run `row` and their states (n,) (1 or 2)."""
        keep = self.states[row] != UNREACHED
        return self.faces[keep], self.states[row][keep]


def face_states(hits: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(F,) uint8 state of each face from a map's laser `hits` and `covered` flags."""
    hits, covered = np.asarray(hits), np.asarray(covered, dtype=bool)
    if hits.shape != covered.shape:
        raise ParameterError(f"hits {hits.shape} and covered {covered.shape} must have one entry per face")
    states = np.where(hits > 0, REACHED_ONLY, UNREACHED).astype(np.uint8)
    states[covered] = REACHED_AND_SEEN
    return states


def _cluster(vertices: np.ndarray, faces: np.ndarray, cell: float):
    """Cell id per vertex, the kept faces in cell ids (first occurrence's winding) and,
    per original face, the index of its kept face (-1 where it collapsed)."""
    cells = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    _, vertex_cell = np.unique(cells, axis=0, return_inverse=True)
    vertex_cell = vertex_cell.ravel()
    tri = vertex_cell[faces]
    alive = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    key = np.sort(tri[alive], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    new_faces = tri[alive][first]
    kept = np.full(len(faces), -1, dtype=np.int64)
    kept[np.flatnonzero(alive)] = inverse.ravel()
    # a collapsed face passes its state to a kept face on one of its cells
    cell_face = np.full(int(vertex_cell.max()) + 1, -1, dtype=np.int64)
    for corner in range(3):
        cell_face[new_faces[:, corner]] = np.arange(len(new_faces))
    for corner in range(3):
        lost = kept < 0
        kept[lost] = cell_face[tri[lost, corner]]
    return vertex_cell, new_faces, kept


def decimate(vertices: np.ndarray, faces: np.ndarray, states: np.ndarray, max_faces: int) -> PageMesh:
    """The mesh with at most `max_faces` faces (unchanged where it already has no more);
    `states` (R, F) are carried over, the highest state where faces merge."""
    vertices, faces = np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)
    states = np.atleast_2d(np.asarray(states, dtype=np.uint8))
    if states.shape[1] != len(faces):
        raise ParameterError(f"states have {states.shape[1]} faces: the mesh has {len(faces)}")
    if max_faces < 1:
        raise ParameterError(f"max_faces {max_faces} is not allowed: must be >= 1")
    if len(faces) <= max_faces:
        return PageMesh(vertices, faces, states, len(faces))
    low, high = 0.0, float(np.ptp(vertices, axis=0).max()) or 1.0  # a high cell merges everything
    best = None
    for _ in range(_BISECTIONS):
        cell = 0.5 * (low + high)
        result = _cluster(vertices, faces, cell)
        if len(result[1]) <= max_faces:
            best, high = result, cell
        else:
            low = cell
    if best is None:
        best = _cluster(vertices, faces, high)
    vertex_cell, new_faces, kept = best
    counts = np.bincount(vertex_cell).astype(float)
    merged = np.stack([np.bincount(vertex_cell, weights=vertices[:, k]) for k in range(3)], axis=1) / counts[:, None]
    used, new_faces = np.unique(new_faces, return_inverse=True)  # drop cells no kept face uses
    new_states = np.zeros((len(states), int(new_faces.size // 3)), dtype=np.uint8)
    alive = kept >= 0
    for row, out in zip(states, new_states):
        np.maximum.at(out, kept[alive], row[alive])
    return PageMesh(merged[used], new_faces.reshape(-1, 3), new_states, len(faces))
