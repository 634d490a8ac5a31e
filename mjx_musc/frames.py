"""Object frames of the task scenes: rotations about the vertical (yaw) and points given in
an object's frame, in NumPy (the scenes' boxes and boards stand upright).

Quaternions are MuJoCo's ``(w, x, y, z)``; angles in radians.
"""

from __future__ import annotations

import numpy as np


def yaw_matrix(yaw: np.ndarray) -> np.ndarray:
  """``(..., 3, 3)`` rotations about the vertical by ``yaw`` rad."""
  c, s = np.cos(yaw), np.sin(yaw)
  z, o = np.zeros_like(c), np.ones_like(c)
  return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                   np.stack([z, z, o], -1)], -2)


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
  """``(..., 4)`` unit quaternions (w, x, y, z) of rotations about the vertical."""
  yaw = np.asarray(yaw, np.float64)
  z = np.zeros_like(yaw)
  return np.stack([np.cos(yaw / 2), z, z, np.sin(yaw / 2)], -1)


def quat_yaw(quat: np.ndarray) -> float:
  """Rotation about the vertical of a quaternion (w, x, y, z), rad."""
  w, x, y, z = np.asarray(quat, np.float64)
  return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def to_world(local: np.ndarray, pos: np.ndarray, yaw: np.ndarray) -> np.ndarray:
  """Points ``(..., 3)`` in an object frame (``pos``, ``yaw``) in world coordinates."""
  return np.einsum("...ij,...j->...i", yaw_matrix(np.asarray(yaw)), local) + pos
