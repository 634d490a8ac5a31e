"""Physics sanity report: is a run's simulated body doing anything meaningful?

A model whose muscles never pull (an MJCF ``<default>`` that gave the muscle actuators
activation dynamics, a sign error, a unit mix-up), or whose tensions sit at the motor's
limit, still produces rollouts, tables and rankings — of nothing. Every runner measures
the rollouts that its results rest on (the original motion; the demo's held postures; the
MAE's training data) and ends with :class:`~mjx_musc.errors.PhysicsSanityError` (exit 3,
run directory marked ``FAILED``, never a table) where they are meaningless.

Measured over ``S`` samples (rollouts × keyframes):

* ``at_limit_fraction``: share of (sample, muscle) tensions ``f ≥ 0.98 f_lim`` (the
  motor's tension limit, where it back-drives), and the largest share of one muscle
  (``muscle_at_limit_max_fraction``, ``muscle_at_limit_max``);
* ``slack_fraction``: share of (sample, muscle) tensions ``f < 1 N``;
* ``posture_error_mean_deg`` / ``_max_deg``: ``‖θ − θ_target‖₂`` over joints, where a
  target exists (the original motion's ``θ_ref``, the held posture), over the samples
  judged (``posture_samples``: the demo's without a push);
* ``following_r2``: how much of the targets' spread the arm follows, the coefficient of
  determination ``R² = 1 − Σ‖θ − θ_target‖² / Σ‖θ_target − mean(θ_target)‖²`` over samples
  (1: on target; ≤ 0: the commands do not move the arm where they point; NaN where the
  targets do not vary).

Thresholds (:class:`SanityThresholds`): the run fails when most tensions are at the
limit (> 50 %) or one muscle is at the limit in most samples (> 50 %), when the muscles produce (almost) no force (> 95 % slack), when the
arm is more than 20° off its targets on average, or when it does not follow its commands
at all (``R² < 0`` with a mean posture error above 10°); it warns (printed, in
``metrics.json``) above 5 % at the limit, 50 % slack, or a mean posture error of 5°.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mjx_musc.errors import PhysicsSanityError

if TYPE_CHECKING:  # the type only: importing the sim layer here would import mujoco.mjx
  from mjx_musc.sim.body import Body

AT_LIMIT_SHARE_OF_LIMIT = 0.98  # a tension this close to f_lim counts as at the limit
SLACK_TENSION_N = 1.0  # below this a muscle counts as slack


@dataclasses.dataclass(frozen=True)
class SanityThresholds:
  """Where a run is meaningless (``fail_*``) or suspicious (``warn_*``).

  Attributes:
    fail_at_limit: largest share of tensions at the motor limit.
    fail_muscle_at_limit: largest share of samples one muscle may spend at the limit
      (antagonists go slack, so a broken model's pinned muscles are a minority of all
      tensions).
    fail_slack: largest share of slack tensions.
    fail_posture_error_deg: largest mean posture error, degrees (the arm neither holds
      nor follows its commands; a working arm is a few degrees off).
    fail_following_r2: smallest ``R²`` of the postures against their targets …
    fail_following_error_deg: … where the mean posture error also exceeds this, degrees
      (a few close targets under pushes can give a low ``R²`` at small errors).
    warn_at_limit: share of tensions at the limit worth a warning.
    warn_slack: share of slack tensions worth a warning.
    warn_posture_error_deg: mean posture error worth a warning, degrees.
  """

  fail_at_limit: float = 0.5
  fail_muscle_at_limit: float = 0.5
  fail_slack: float = 0.95
  fail_posture_error_deg: float = 20.0
  fail_following_r2: float = 0.0
  fail_following_error_deg: float = 10.0
  warn_at_limit: float = 0.05
  warn_slack: float = 0.5
  warn_posture_error_deg: float = 5.0


def physics_sanity(tension: np.ndarray, motor_limit: np.ndarray | float, *, what: str,
                   theta: np.ndarray | None = None, theta_target: np.ndarray | None = None,
                   posture_samples: np.ndarray | None = None,
                   muscle_names: Sequence[str] | None = None,
                   thresholds: SanityThresholds = SanityThresholds()) -> dict[str, Any]:
  """The sanity report of one set of rollouts.

  Args:
    tension: ``(..., n)`` measured muscle tensions, N (any leading sample axes).
    motor_limit: ``(n,)`` or scalar motor tension limits ``f_lim``, N.
    what: which rollouts these are (named in messages).
    theta: ``(..., n_joints)`` joint angles, rad, or ``None``.
    theta_target: the targets of ``theta``, broadcastable to it, rad.
    posture_samples: ``theta.shape[:-1]`` booleans: the samples whose posture is judged
      (e.g. those without a push: a push's deflection is the experiment, not an error);
      ``None``: all.
    muscle_names: ``(n,)`` names for the messages.
    thresholds: where to fail and warn.

  Returns:
    ``{what, samples, at_limit_fraction, slack_fraction, posture_error_mean_deg,
    posture_error_max_deg, following_r2, warnings, failures}`` (JSON-ready; the posture
    entries are absent without ``theta``). Non-finite samples are left out (a NaN is
    reported by the runner's own check, with its scenario).
  """
  f = np.asarray(tension, np.float64)
  f = f.reshape(-1, f.shape[-1])
  lim = np.broadcast_to(np.asarray(motor_limit, np.float64), f.shape[-1:])
  f = f[np.isfinite(f).all(-1)]
  t = thresholds
  out: dict[str, Any] = {"what": what, "samples": int(f.shape[0])}
  warnings: list[str] = []
  failures: list[str] = []
  if f.size:
    pinned = f >= AT_LIMIT_SHARE_OF_LIMIT * lim
    at_limit = float(np.mean(pinned))
    per_muscle = pinned.mean(0)
    slack = float(np.mean(f < SLACK_TENSION_N))
    worst = int(np.argmax(per_muscle))
    out.update(at_limit_fraction=at_limit, slack_fraction=slack,
               muscle_at_limit_max_fraction=float(per_muscle[worst]),
               muscle_at_limit_max=muscle_names[worst] if muscle_names else worst)
    if at_limit > t.fail_at_limit:
      failures.append(f"{at_limit:.0%} of the tensions sit at the motor limit "
                      f"(> {t.fail_at_limit:.0%})")
    elif per_muscle[worst] > t.fail_muscle_at_limit:
      failures.append(f"muscle {out['muscle_at_limit_max']} sits at the motor limit in "
                      f"{per_muscle[worst]:.0%} of the samples (> {t.fail_muscle_at_limit:.0%})")
    elif at_limit > t.warn_at_limit:
      warnings.append(f"{at_limit:.1%} of the tensions at the motor limit")
    if slack > t.fail_slack:
      failures.append(f"{slack:.0%} of the tensions are below {SLACK_TENSION_N:g} N: the "
                      f"muscles produce no force (> {t.fail_slack:.0%})")
    elif slack > t.warn_slack:
      warnings.append(f"{slack:.0%} of the tensions slack (< {SLACK_TENSION_N:g} N)")
  if theta is not None and theta_target is not None:
    th = np.asarray(theta, np.float64)
    tg = np.broadcast_to(np.asarray(theta_target, np.float64), th.shape)
    th, tg = th.reshape(-1, th.shape[-1]), tg.reshape(-1, th.shape[-1])
    ok = np.isfinite(th).all(-1) & np.isfinite(tg).all(-1)
    if posture_samples is not None:
      ok &= np.asarray(posture_samples, bool).reshape(-1)
    out["posture_samples"] = int(ok.sum())
    th, tg = th[ok], tg[ok]
    if th.size:
      err = np.linalg.norm(th - tg, axis=-1)
      spread = float(np.sum((tg - tg.mean(0)) ** 2))
      r2 = 1.0 - float(np.sum(err ** 2)) / spread if spread > 1e-12 else float("nan")
      out.update(posture_error_mean_deg=float(np.rad2deg(err.mean())),
                 posture_error_max_deg=float(np.rad2deg(err.max())), following_r2=r2)
      mean = out["posture_error_mean_deg"]
      if mean > t.fail_posture_error_deg:
        failures.append(f"the arm is {mean:.1f}° off its targets on average (> "
                        f"{t.fail_posture_error_deg:g}°): it neither holds nor follows its "
                        "commands")
      elif (np.isfinite(r2) and r2 < t.fail_following_r2
            and mean > t.fail_following_error_deg):
        failures.append(f"the arm does not follow its commands: R² {r2:.2f} of the postures "
                        f"against their targets (< {t.fail_following_r2:g}), mean error "
                        f"{mean:.1f}°")
      elif mean > t.warn_posture_error_deg:
        warnings.append(f"mean posture error {out['posture_error_mean_deg']:.1f}° "
                        f"(> {t.warn_posture_error_deg:g}°)")
  out["warnings"], out["failures"] = warnings, failures
  return out


def format_sanity(report: dict[str, Any]) -> str:
  """One line: ``physics check (original motion): 0.0 % at limit, 2 % slack, …``."""
  parts = []
  if "at_limit_fraction" in report:
    parts += [f"{report['at_limit_fraction']:.1%} of tensions at the motor limit",
              f"{report['slack_fraction']:.1%} slack"]
  if "posture_error_mean_deg" in report:
    parts.append(f"posture error {report['posture_error_mean_deg']:.2f}° mean "
                 f"({report['posture_error_max_deg']:.2f}° max)")
    if np.isfinite(report["following_r2"]):
      parts.append(f"R² {report['following_r2']:.3f}")
  status = ("FAILED: " + "; ".join(report["failures"]) if report["failures"]
            else "WARNING: " + "; ".join(report["warnings"]) if report["warnings"] else "ok")
  return f"physics check ({report['what']}, {report['samples']} samples): " + \
      ", ".join(parts) + f" — {status}"


def check_sanity(reports: Sequence[dict[str, Any]], mjcf: str) -> None:
  """Raise :class:`PhysicsSanityError` if any report failed.

  Args:
    reports: from :func:`physics_sanity`.
    mjcf: the body's MJCF, named in the message (where to look first).
  """
  failed = [r for r in reports if r["failures"]]
  if failed:
    raise PhysicsSanityError(
        f"the simulated body does not behave ({_why(failed)}). Nothing was tabulated. "
        f"Check the MJCF {mjcf} (muscle tendons, masses, joint ranges), body.unit, the "
        "controller and the body model (an MAE whose CTRL misses its targets drives the "
        "original motion astray: its EST/CTRL errors are in metrics.json); `mjx-musc "
        "experiment=demo` on the same body shows the muscles' tensions and posture errors; "
        "run.physics_check=warn goes on regardless")


def _why(failed: Sequence[dict[str, Any]]) -> str:
  return "; ".join(f"{r['what']}: {', '.join(r['failures'])}" for r in failed)


def record_sanity(reports: Sequence[dict[str, Any]], *, metrics: dict[str, Any],
                  say: Callable[[str], None], mjcf: str,
                  save: Callable[[dict[str, Any]], Any], fail: bool = True) -> None:
  """Print the reports and add them to ``metrics["physics_check"]``; where one failed and
  ``fail`` (``run.physics_check=fail``), save ``metrics`` (the run's ``metrics.json``, for
  inspection) and raise :class:`PhysicsSanityError`, else say so and go on."""
  metrics.setdefault("physics_check", []).extend(reports)
  for r in reports:
    say("      " + format_sanity(r))
  failed = [r for r in reports if r["failures"]]
  if failed and fail:
    save(metrics)
    check_sanity(reports, mjcf)
  elif failed:
    say(f"      WARNING: the physics check failed ({_why(failed)}); going on "
        "(run.physics_check=warn): the results below may be meaningless")


def record_point_sanity(point_reports: Sequence[Sequence[dict[str, Any]]], *,
                        metrics: dict[str, Any], say: Callable[[str], None], mjcf: str,
                        save: Callable[[dict[str, Any]], Any], fail: bool = True) -> None:
  """:func:`record_sanity` for a sweep: one list of reports per point.

  A point may be extreme on purpose (a limiter below the motion's tensions, a strong
  degradation), so a failing point is named (printed; ``metrics["physics_check_points"]``)
  and the sweep goes on; it stops, as :func:`record_sanity` does, only when every point
  fails. ``metrics["physics_check"]`` holds the first point's reports."""
  failing = [(p, [r for r in reps if r["failures"]]) for p, reps in enumerate(point_reports)]
  failing = [(p, f) for p, f in failing if f]
  metrics["physics_check"] = list(point_reports[0]) if point_reports else []
  metrics["physics_check_points"] = [{"point": p, "failures": _why(f)} for p, f in failing]
  say(f"      physics check of {len(point_reports)} point(s): "
      + (f"{len(failing)} failed" if failing else "all ok"))
  for p, f in failing[:10]:
    say(f"      WARNING: point {p}: {_why(f)}")
  if failing and len(failing) == len(point_reports):
    if fail:
      save(metrics)
      raise PhysicsSanityError(f"every sweep point fails the physics check (point 0: "
                               f"{_why(failing[0][1])}); nothing was tabulated. Check the "
                               f"MJCF {mjcf}, body.unit, the controller and the body model; "
                               "run.physics_check=warn goes on regardless")
    say("      WARNING: every point failed the physics check; going on "
        "(run.physics_check=warn): the results below may be meaningless")


def physics_reports(body: Body, *, original_tension: np.ndarray, original_theta: np.ndarray,
                    theta_ref: np.ndarray, teaching_tension: np.ndarray
                    ) -> list[dict[str, Any]]:
  """The physics check of a protocol run (comparison, sweep point, task): the original
  motion against ``θ_ref`` and the teachings' tensions.

  Args:
    original_tension: ``(..., T, n)`` N; original_theta: ``(..., T, n_joints)`` rad.
    theta_ref: ``(T, n_joints)`` rad; teaching_tension: ``(..., T, n)`` N.
  """
  limit, names = body.unit["motor_tension_limit"], body.spec.muscle_names
  return [physics_sanity(original_tension, limit, what="original motion",
                         theta=original_theta, theta_target=theta_ref, muscle_names=names),
          physics_sanity(teaching_tension, limit, what="teachings", muscle_names=names)]
