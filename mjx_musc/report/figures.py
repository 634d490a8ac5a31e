"""Figures of the comparison (error series, ``E`` bars, ``E`` against the teaching's
magnitude, one teaching's joint angles, the ORACLE and multi-demonstration panels) and of
the sweep (``E`` against one axis). Each returns a matplotlib ``Figure``; the runners save
them (:meth:`mjx_musc.runs.RunDir.save_figure`) and :mod:`mjx_musc.report.analysis` shows them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from mjx_musc.report import plotting
from mjx_musc.report.tables import LIMITER_LABELS


def _time(n_keyframes: int, period: float) -> np.ndarray:
  return period * (1 + np.arange(n_keyframes))


def error_series_figure(series: np.ndarray | Sequence[np.ndarray], methods: Sequence[str], limiter: Sequence[bool],
                        period: float, *, band: bool, title: str) -> Figure:
  """``‖θ_data − θ_rep‖`` (deg) over time per method, one panel per limiter setting.

  Args:
    series: ``(L, M, T)`` one teaching, or with ``band`` one ``(N_l, M, T)`` array per
      limiter setting (mean line, 25–75 % band over its teachings).
  """
  fig = Figure(figsize=(10, 3.4 * len(limiter)), layout="constrained")
  axes = np.atleast_1d(fig.subplots(len(limiter), 1, sharex=True))
  t = _time(np.shape(series[0])[-1], period)
  colors = plotting._colors(len(methods))
  for li, on in enumerate(limiter):
    ax = axes[li]
    for mi, name in enumerate(methods):
      if band:
        x = series[li][:, mi]
        ax.plot(t, x.mean(0), color=colors[mi], lw=1.2, label=name)
        lo, hi = np.percentile(x, [25, 75], axis=0)
        ax.fill_between(t, lo, hi, color=colors[mi], alpha=0.12, lw=0)
      else:
        ax.plot(t, series[li, mi], color=colors[mi], lw=1.2, label=name)
    ax.set_ylabel("|θ_data − θ_rep| (deg)")
    ax.set_title(f"limiter {LIMITER_LABELS[bool(on)]}", fontsize="medium")
    ax.grid(alpha=0.3)
  axes[0].legend(ncol=min(len(methods), 5), fontsize="small")
  axes[-1].set_xlabel("time (s)")
  fig.suptitle(title)
  return fig


def e_bars_figure(rows: Sequence[Mapping[str, Any]], methods: Sequence[str],
                  limiter: Sequence[bool], n_teachings: int | str) -> Figure:
  """Mean ``E`` per method with 95 % CIs, one panel per limiter setting."""
  fig = Figure(figsize=(4.6 * len(limiter), 3.6), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(limiter), sharey=True))
  colors = plotting._colors(len(methods))
  for li, on in enumerate(limiter):
    label = LIMITER_LABELS[bool(on)]
    block = {r["method"]: r for r in rows if r["limiter"] == label}
    mean = np.array([block[m]["mean_deg"] for m in methods])
    err = np.array([[mean[i] - block[m]["ci95_low_deg"], block[m]["ci95_high_deg"] - mean[i]]
                    for i, m in enumerate(methods)]).T
    ax = axes[li]
    ax.bar(np.arange(len(methods)), mean, yerr=err, color=colors, capsize=3)
    ax.set_xticks(np.arange(len(methods)), methods, rotation=45, ha="right")
    ax.set_title(f"limiter {label}", fontsize="medium")
    ax.grid(alpha=0.3, axis="y")
  axes[0].set_ylabel("E = mean_t |θ_data − θ_rep| (deg)")
  fig.suptitle(f"reproduction error over {n_teachings} teachings (95 % CI)")
  return fig


#: Methods drawn in colour, with their fitted lines, in :func:`deviation_figure` (own
#: colours: the method palette's grey for NONE would read as "other methods").
DEVIATION_HIGHLIGHT = {"ALL": "C0", "THETA": "C1", "NONE": "C3", "W-H": "C2", "W-S": "C4"}


def deviation_figure(E: np.ndarray, D: np.ndarray, methods: Sequence[str],
                     limiter: Sequence[bool], valid: np.ndarray,
                     fits: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> Figure:
  """``E`` against the teaching's magnitude ``D`` per teaching, a panel per limiter
  setting: :data:`DEVIATION_HIGHLIGHT` in colour with their fitted ``E = a + b·D``
  (:func:`deviation_fits`), the other methods grey.

  Args:
    E: ``(L, N, M)`` degrees; D: ``(L, N)`` degrees; valid: ``(L, N)`` teachings kept.
  """
  fig = Figure(figsize=(5.0 * len(limiter), 4.0), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(limiter), sharey=True))
  for li, on in enumerate(limiter):
    label, ax, keep = LIMITER_LABELS[bool(on)], axes[li], valid[li]
    d = D[li, keep]
    grey = [mi for mi, m in enumerate(methods) if m not in DEVIATION_HIGHLIGHT]
    for k, mi in enumerate(grey):
      ax.scatter(d, E[li, keep, mi], s=6, color="0.75", lw=0,
                 label="other methods" if k == 0 else None)
    xs = np.linspace(d.min(), d.max(), 2) if d.size else np.zeros(0)
    for mi, name in enumerate(methods):
      if name not in DEVIATION_HIGHLIGHT:
        continue
      f = fits[label][name]
      color = DEVIATION_HIGHLIGHT[name]
      ax.scatter(d, E[li, keep, mi], s=16, color=color, lw=0, alpha=0.8)
      ax.plot(xs, f["a"] + f["b"] * xs, color=color, lw=1.4,
              label=f"{name}: {f['a']:.2f} + {f['b']:.3f}·D")
    ax.set_xlabel("D = mean_t ‖θ_data − θ_orig‖ (deg)")
    ax.set_title(f"limiter {label}, {int(keep.sum())} teachings", fontsize="medium")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small")
  axes[0].set_ylabel("E (deg)")
  fig.suptitle("E against the teaching's magnitude D (OLS fits)")
  return fig


def teaching_figure(theta_ref: np.ndarray, theta_orig: np.ndarray, theta_data: np.ndarray,
                    theta_rep: Mapping[str, np.ndarray], joint_names: Sequence[str],
                    period: float, title: str) -> Figure:
  """Joint angles of one teaching: original target and motion, teaching, reproductions."""
  nj = len(joint_names)
  fig = Figure(figsize=(10, 1.9 * nj), layout="constrained")
  axes = np.atleast_1d(fig.subplots(nj, 1, sharex=True))
  t = _time(theta_ref.shape[0], period)
  for j, ax in enumerate(axes):
    ax.plot(t, np.rad2deg(theta_ref[:, j]), "k:", lw=1, label="θ_ref")
    ax.plot(t, np.rad2deg(theta_orig[:, j]), color="0.5", lw=1, label="original")
    ax.plot(t, np.rad2deg(theta_data[:, j]), "k", lw=1.6, label="teaching θ_data")
    for i, (name, th) in enumerate(theta_rep.items()):
      ax.plot(t, np.rad2deg(th[:, j]), color=f"C{i}", lw=1, ls="--", label=f"{name} θ_rep")
    ax.set_ylabel(f"{joint_names[j]} (deg)", fontsize="small")
    ax.grid(alpha=0.3)
  axes[0].legend(ncol=3, fontsize="small")
  axes[-1].set_xlabel("time (s)")
  fig.suptitle(title)
  return fig


def oracle_figure(rows: Sequence[Mapping[str, Any]], loss: np.ndarray, names: Sequence[str],
                  limiter: Sequence[bool], valid: np.ndarray) -> Figure:
  """``E`` of the methods and the ORACLE on the same teachings (bars, 95 % CI), and the
  ORACLE's descent: mean ``E`` per gradient step (``loss`` ``(L, K, steps)``)."""
  fig = Figure(figsize=(4.6 * len(limiter) + 4.0, 3.6), layout="constrained")
  axes = fig.subplots(1, len(limiter) + 1)
  colors = plotting._colors(len(names))
  for li, on in enumerate(limiter):
    label = LIMITER_LABELS[bool(on)]
    block = {r["method"]: r for r in rows if r["limiter"] == label}
    mean = np.array([block[m]["mean_deg"] for m in names])
    err = np.array([[mean[i] - block[m]["ci95_low_deg"], block[m]["ci95_high_deg"] - mean[i]]
                    for i, m in enumerate(names)]).T
    ax = axes[li]
    ax.bar(np.arange(len(names)), mean, yerr=np.nan_to_num(err), color=colors, capsize=3)
    ax.set_xticks(np.arange(len(names)), names, rotation=45, ha="right")
    ax.set_title(f"limiter {label}, {int(valid[li].sum())} teachings", fontsize="medium")
    ax.grid(alpha=0.3, axis="y")
    axes[-1].plot(np.arange(loss.shape[-1]), np.nanmean(np.where(valid[li][:, None],
                                                                 loss[li], np.nan), axis=0),
                  label=f"limiter {label}")
  axes[0].set_ylabel("E (deg)")
  axes[-1].set_xlabel("gradient step")
  axes[-1].set_ylabel("ORACLE's E, mean over teachings (deg)")
  axes[-1].legend(fontsize="small")
  axes[-1].grid(alpha=0.3)
  fig.suptitle("ORACLE (Δl by gradient descent on the hidden θ_data) beside the methods")
  return fig


def learning_curve_figure(history: Sequence[Mapping[str, float]], references: Mapping[str, float],
                          best_epoch: int) -> Figure:
  """LEARNED's training: ``E`` per epoch on the training minibatches (through the
  differentiated program) and on the validation teachings (the methods' program), with
  the reference methods' ``E`` on the validation teachings as horizontal lines
  (``references``: ``{"E_<method>_deg": value}``) and the kept epoch marked."""
  fig = Figure(figsize=(6.4, 3.8), layout="constrained")
  ax = fig.subplots()
  epoch = np.asarray([r["epoch"] for r in history])
  ax.plot(epoch[1:], [r["train_loss_deg"] for r in history[1:]], "o-", label="training")
  ax.plot(epoch, [r["val_E_deg"] for r in history], "s-", label="validation")
  for i, (key, value) in enumerate(references.items()):
    ax.axhline(value, color=f"C{i + 2}", ls="--", lw=1, label=key[2:-4] + " (validation)")
  ax.axvline(best_epoch, color="0.5", lw=0.8, ls=":", label=f"kept: epoch {best_epoch}")
  ax.set_xlabel("epoch (0: untrained, its base method)")
  ax.set_ylabel("E (deg)")
  ax.grid(alpha=0.3)
  ax.legend(fontsize="small")
  fig.suptitle("LEARNED: compensation network trained through the reproduction")
  return fig


def demonstrations_figure(rows: Sequence[Mapping[str, Any]], names: Sequence[str],
                          deviation: np.ndarray) -> Figure:
  """``E`` (mean, 95 % CI) against the number of combined demonstrations per method; the
  dotted line is how far single demonstrations stray from the intended correction."""
  fig = Figure(figsize=(5.5, 3.8), layout="constrained")
  ax = fig.subplots()
  for color, name in zip(plotting._colors(len(names)), names, strict=True):
    r = [x for x in rows if x["method"] == name]
    d = np.array([x["demonstrations"] for x in r])
    m = np.array([x["mean_deg"] for x in r])
    lo = np.array([x["ci95_low_deg"] for x in r])
    hi = np.array([x["ci95_high_deg"] for x in r])
    ax.plot(d, m, "o-", color=color, label=name)
    ax.fill_between(d, lo, hi, color=color, alpha=0.2)
  ax.axhline(float(np.mean(deviation)), color="k", ls=":", lw=1,
             label="one demonstration vs intended")
  ax.set_xscale("log", base=2)
  ax.set_xlabel("demonstrations combined D")
  ax.set_ylabel("E vs the intended correction (deg)")
  ax.grid(alpha=0.3)
  ax.legend(fontsize="small")
  return fig


def axis_slice(points: Sequence[Mapping[str, float]], axis: str, base: Mapping[str, float],
           grid: bool) -> list[int]:
  """Points along ``axis`` with every other axis at the value nearest its base."""
  if not grid:
    return sorted(range(len(points)), key=lambda p: points[p][axis])
  others = {}
  for key in points[0]:
    if key != axis:
      vals = sorted({pt[key] for pt in points})
      others[key] = min(vals, key=lambda v: abs(v - base[key]))
  idx = [p for p, pt in enumerate(points) if all(pt[k] == v for k, v in others.items())]
  return sorted(idx, key=lambda p: points[p][axis])


def e_errorbar(ax: Any, x: np.ndarray, rows: Sequence[Mapping[str, Any]], color: Any,
                label: str) -> None:
  """One method's ``E`` (mean, 95 % CI) at ``x`` from its table rows."""
  get = lambda k: np.asarray([r[k] for r in rows], float)
  mean, lo, hi = get("mean_deg"), get("ci95_low_deg"), get("ci95_high_deg")
  ax.errorbar(x, mean, yerr=np.abs(np.stack([mean - lo, hi - mean])), marker="o", ms=3,
              capsize=2, lw=1.2, color=color, label=label)


def label_panel(ax: Any, limiter_label: str, xlabel: str) -> None:
  ax.set_title(f"limiter {limiter_label}", fontsize="medium")
  ax.set_xlabel(xlabel)
  ax.grid(alpha=0.3)


def finish_e_figure(fig: Figure, axes: Sequence[Any], title: str) -> None:
  axes[0].set_ylabel("E (deg), mean and 95 % CI")
  axes[0].legend(ncol=3, fontsize="small")
  fig.suptitle(title, fontsize="medium")


def e_against_axis_figure(rows: Sequence[Mapping[str, Any]], axis: str, point_ids: Sequence[int],
                          points: Sequence[Mapping[str, float]], methods: Sequence[str],
                          limiter: Sequence[bool], n_teachings: int, note: str) -> Figure:
  """``E`` (mean, 95 % CI) against one axis, a line per method, a panel per limiter."""
  fig = Figure(figsize=(5.0 * len(limiter), 3.8), layout="constrained")
  axes = fig.subplots(1, len(limiter), squeeze=False)[0]
  colors = plotting._colors(len(methods))
  index = {(r["point"], r["limiter"], r["method"]): r for r in rows
           if r["n_teachings"] == n_teachings}
  x = np.asarray([points[p][axis] for p in point_ids])
  for ax, on in zip(axes, limiter):
    label = LIMITER_LABELS[bool(on)]
    for mi, m in enumerate(methods):
      e_errorbar(ax, x, [index[(p, label, m)] for p in point_ids], colors[mi], m)
    label_panel(ax, label, axis)
  finish_e_figure(fig, axes, f"E against {axis} ({n_teachings} teachings; {note})")
  return fig
