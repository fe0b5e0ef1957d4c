"""Rotation matrices about the coordinate axes (right-handed, angles in degrees), ``(3,3) float64``.

The renderer's view grid (:func:`nssm.views.render.view_rotations`), the align stage's yaw and the
ICP baseline all use these, so a yaw means the same rotation everywhere.
"""

from __future__ import annotations

import numpy as np


def rot_x(deg: float) -> np.ndarray:
    """Rotation by ``deg`` degrees about +X."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    """Rotation by ``deg`` degrees about +Y (the yaw of the view grid)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(deg: float) -> np.ndarray:
    """Rotation by ``deg`` degrees about +Z (the camera axis: the roll of the view grid)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
