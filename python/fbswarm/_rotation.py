"""The rotation angle between attitudes, the one numpy form the Python layer uses (plots,
summaries, the MuJoCo comparison)."""

from __future__ import annotations

import numpy as np


def angles(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Rotation angles (rad) of qa⁻¹ ⊗ qb for unit quaternions (w, x, y, z), row by row (rows
    broadcast: one ``qa`` against many ``qb``): 2·atan2(‖vector part‖, |scalar|), which keeps
    small angles accurate (an arccos of the scalar part loses them below ~1e-6°) and ignores
    the quaternions' signs."""
    qa = np.atleast_2d(np.asarray(qa, dtype=float))
    qb = np.atleast_2d(np.asarray(qb, dtype=float))
    qa = qa / np.linalg.norm(qa, axis=1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=1, keepdims=True)
    w = np.sum(qa * qb, axis=1)
    v = qa[:, :1] * qb[:, 1:] - qb[:, :1] * qa[:, 1:] - np.cross(qa[:, 1:], qb[:, 1:])
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))
