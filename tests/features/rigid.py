"""Hypothesis strategies for the descriptors' invariance tests: rotations, rigid motions, scales."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st


def rotation_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    """(3, 3) rotation of the quaternion ``q`` (any non-zero length; normalised here)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# Quaternions away from zero length: every rotation is reachable.
rotations = st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: np.linalg.norm(q) > 0.2).map(rotation_matrix)
translations = st.tuples(*[st.floats(-0.5, 0.5)] * 3).map(lambda t: np.asarray(t, dtype=np.float64))
scales = st.floats(0.5, 2.0)


def moved(points: np.ndarray, normals: np.ndarray, rot: np.ndarray, shift: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals under x -> rot x + shift, as float32 (as a sensor would deliver them)."""
    return ((points.astype(np.float64) @ rot.T + shift).astype(np.float32),
            (normals.astype(np.float64) @ rot.T).astype(np.float32))
