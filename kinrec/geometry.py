"""Rigid transforms shared by recognition and evaluation."""

from __future__ import annotations

import numpy as np


def rigid_inverse(T: np.ndarray) -> np.ndarray:  # noqa: N803
    """Inverse of a (4, 4) rigid transform."""
    R, t = T[:3, :3], T[:3, 3]  # noqa: N806
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:  # noqa: N803
    """(N, 3) points moved by the (4, 4) transform T (float64 math, float32 out)."""
    p = np.asarray(points, dtype=np.float64)
    return (p @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
