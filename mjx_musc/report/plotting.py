"""Figures of batched rollouts (Matplotlib's object API: no pyplot, no global backend).

Every function takes NumPy arrays with a leading scenario axis, draws the scenarios
``which`` (one row each, unless noted) and returns a :class:`matplotlib.figure.Figure`;
:func:`save_figure` writes it atomically. In Jupyter, display the returned figure.
"""

from __future__ import annotations

import io
import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from mjx_musc.runs import atomic_write_bytes


def _which(n: int, which: Sequence[int] | None) -> list[int]:
  return list(range(n)) if which is None else [int(i) for i in which]


def _rows(n: int, title: str, *, width: float = 9.0, row_height: float = 2.0
          ) -> tuple[Figure, np.ndarray]:
  fig = Figure(figsize=(width, 0.8 + row_height * max(n, 1)), layout="constrained")
  axes = fig.subplots(max(n, 1), 1, sharex=True, squeeze=False)[:, 0]
  fig.suptitle(title)
  return fig, axes


def _colors(n: int) -> list[Any]:
  cmap = colormaps["tab10" if n <= 10 else "tab20"]
  return [cmap(i % cmap.N) for i in range(n)]


def _lines(time: np.ndarray, values: np.ndarray, which: Sequence[int] | None, names: Sequence[str],
           title: str, ylabel: str, *, reference: np.ndarray | None = None,
           hline: float | None = None, hline_label: str = "") -> Figure:
  """One row per scenario, one line per component (the last axis of ``values``)."""
  rows = _which(values.shape[0], which)
  fig, axes = _rows(len(rows), title)
  colors = _colors(values.shape[-1])
  for ax, b in zip(axes, rows):
    for j in range(values.shape[-1]):
      ax.plot(time, values[b, :, j], color=colors[j], lw=1.2, label=names[j])
      if reference is not None:
        ax.axhline(reference[b, j], color=colors[j], lw=0.8, ls="--")
    if hline is not None:
      ax.axhline(hline, color="k", lw=0.8, ls=":", label=hline_label or None)
    ax.set_ylabel(ylabel)
    ax.set_title(f"scenario {b}", fontsize="small", loc="left")
    ax.grid(alpha=0.3)
  axes[-1].set_xlabel("time (s)")
  handles, labels = axes[0].get_legend_handles_labels()
  fig.legend(handles, labels, loc="outside right upper", fontsize="small")
  return fig


def plot_joint_angles(time: np.ndarray, theta: np.ndarray, joint_names: Sequence[str], *,
                      theta_ref: np.ndarray | None = None,
                      which: Sequence[int] | None = None) -> Figure:
  """Joint angles ``(B, T, n_joints)`` rad, in degrees; dashed: ``theta_ref`` ``(B, n_joints)``."""
  ref = None if theta_ref is None else np.rad2deg(theta_ref)
  return _lines(time, np.rad2deg(theta), which, joint_names,
                "Joint angles (dashed: commanded posture)" if ref is not None else "Joint angles",
                "angle (deg)", reference=ref)


def plot_tensions(time: np.ndarray, tension: np.ndarray, muscle_names: Sequence[str], *,
                  f_max: float | None = None, which: Sequence[int] | None = None) -> Figure:
  """Muscle tensions ``(B, T, n)`` N; ``f_max`` draws the limiter threshold."""
  return _lines(time, tension, which, muscle_names, "Muscle tensions", "tension (N)",
                hline=f_max, hline_label="limiter f_max")


def plot_delta_l_e(time: np.ndarray, delta_l_e: np.ndarray, muscle_names: Sequence[str], *,
                   which: Sequence[int] | None = None, enabled: bool = True) -> Figure:
  """Tension-limiter state ``Δl_e`` ``(B, T, n)`` m, drawn in mm."""
  title = "Tension limiter state Δl_e" + ("" if enabled else " (limiter off)")
  return _lines(time, 1e3 * delta_l_e, which, muscle_names, title, "Δl_e (mm)")


def plot_external_force(time: np.ndarray, force: np.ndarray, *,
                        which: Sequence[int] | None = None) -> Figure:
  """The simulated human's force ``(B, T, 3)`` N: components and norm."""
  norm = np.linalg.norm(force, axis=-1, keepdims=True)
  return _lines(time, np.concatenate([force, norm], axis=-1), which,
                ["F_x", "F_y", "F_z", "|F|"], "External force at the force site", "force (N)")


def plot_hand_path(site_pos: np.ndarray, *, rest: np.ndarray | None = None,
                   which: Sequence[int] | None = None, site_name: str = "hand") -> Figure:
  """Paths of a site ``(B, T, 3)`` m in side (x–z) and top (x–y) views, in cm.

  ``rest`` ``(B, 3)`` marks the site at the commanded posture (×); ○ marks the first
  recorded position.
  """
  rows = _which(site_pos.shape[0], which)
  fig = Figure(figsize=(10.0, 4.8), layout="constrained")
  axes = fig.subplots(1, 2)
  fig.suptitle(f"Path of site '{site_name}' (○ first keyframe, × commanded posture)")
  colors = _colors(len(rows))
  for (ax, (i, j), view) in zip(axes, [(0, 2), (0, 1)], ["side view", "top view"]):
    for c, b in zip(colors, rows):
      p = 100.0 * site_pos[b]
      ax.plot(p[:, i], p[:, j], color=c, lw=1.2, label=f"scenario {b}")
      ax.plot(p[0, i], p[0, j], "o", color=c, ms=5, mfc="none")
      if rest is not None:
        ax.plot(100.0 * rest[b, i], 100.0 * rest[b, j], "x", color=c, ms=7)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("z (cm)" if j == 2 else "y (cm)")
    ax.set_title(view, fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
  axes[1].legend(fontsize="small", loc="best")
  return fig


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: int = 110) -> pathlib.Path:
  """Save ``fig`` atomically; the format follows the suffix (``.png``, ``.pdf``)."""
  path = pathlib.Path(path)
  buf = io.BytesIO()
  fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=dpi)
  return atomic_write_bytes(path, buf.getvalue())


def demo_figures(time: np.ndarray, rec: Mapping[str, np.ndarray] | Any, *,
                 joint_names: Sequence[str], muscle_names: Sequence[str],
                 theta_ref: np.ndarray | None = None, hand_rest: np.ndarray | None = None,
                 hand_index: int = 0, hand_name: str = "hand", f_max: float | None = None,
                 limiter_enabled: bool = False, which: Sequence[int] | None = None
                 ) -> dict[str, Figure]:
  """The demo's figures, by file stem, from a recording (a ``Recording`` or its arrays)."""
  get = (lambda k: np.asarray(rec[k])) if isinstance(rec, Mapping) else (
      lambda k: np.asarray(getattr(rec, k)))
  return {
      "joint_angles": plot_joint_angles(time, get("theta"), joint_names, theta_ref=theta_ref,
                                        which=which),
      "tensions": plot_tensions(time, get("tension"), muscle_names,
                                f_max=f_max if limiter_enabled else None, which=which),
      "delta_l_e": plot_delta_l_e(time, get("delta_l_e"), muscle_names, which=which,
                                  enabled=limiter_enabled),
      "external_force": plot_external_force(time, get("external_force"), which=which),
      "hand_path": plot_hand_path(get("site_pos")[:, :, hand_index], rest=hand_rest,
                                  which=which, site_name=hand_name),
  }
