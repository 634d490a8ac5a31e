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

* ``path_jumps`` (where the rollouts recorded the muscles' path lengths): keyframes at
  which a muscle's recorded path length ``L`` is more than :data:`PATH_JUMP_M` (1 mm) off
  C MuJoCo's ``L(θ)`` at the recorded posture (:func:`mjx_musc.sim.reference.path_lengths`,
  float64), with the worst ones named (rollout, keyframe, muscle, both lengths). A correct
  float32 MJX path agrees to ~1e-6 m; MJX 3.17's own sphere/cylinder wrap flipped to the
  far side of the geom near grazing (+20 … +120 mm, docs/upstream_wrap.md), which the
  project's robust wrap (:mod:`mjx_musc.sim.wrap`) removes, so any jump is a regression
  (or a posture at a discontinuity of the MJCF's own wrap model) and is warned about.

* ``teaching_deviation_mean_deg`` (a protocol run's original motion, where the teachings'
  postures are known): the teachings' mean deviation ``D`` from the original motion
  (:func:`mjx_musc.report.tables.deviation_deg`, mean over teachings), against which the
  motion's own miss of ``θ_ref`` (``posture_error_mean_deg``) is judged: a teaching that
  changes the motion less than the motion misses its targets teaches noise.

Thresholds (:class:`SanityThresholds`): the run fails when most tensions are at the
limit (> 50 %) or one muscle is at the limit in most samples (> 50 %), when the muscles
produce (almost) no force (> 95 % slack), when the arm is more than 20° off its targets on
average, or when it does not follow its commands at all (``R² < 0`` with a mean posture
error above 10°); it warns (printed, in ``metrics.json``) above 5 % at the limit, 50 %
slack, a mean posture error of 5°, or an original motion that misses ``θ_ref`` by more
than half of ``D``.

Every message names what to change (:class:`FixKeys`: the config keys of the run):
tensions at the limit suggest a ``body.unit.motor_tension_limit`` from the tensions the
commands asked for (:func:`motor_limit_suggestion`, in the report as
``suggested_motor_tension_limit_n``); a posture error names the joints and keyframes that
miss most (``posture_error_joint_mean_deg``, ``posture_misses_worst``) and the keys that
place the postures (``body.posture_range``, the motion's waypoints).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mjx_musc.errors import PhysicsSanityError
from mjx_musc.report.tables import deviation_deg

if TYPE_CHECKING:  # the type only: importing the sim layer here would import mujoco.mjx
  from mjx_musc.sim.body import Body

AT_LIMIT_SHARE_OF_LIMIT = 0.98  # a tension this close to f_lim counts as at the limit
PATH_JUMP_M = 1e-3  # a recorded path length this far off C's L(θ) is a jump
PATH_JUMPS_LISTED = 5  # the worst jumps named in a report
SLACK_TENSION_N = 1.0  # below this a muscle counts as slack
NEEDED_PERCENTILE = 99.0  # the tension a suggested motor limit must hold (per muscle)
# Pinned tensions are clipped at the limit, so measured ones only bound the need from below:
# without the commanded tensions, suggest this multiple of the measured ones (a first step).
MEASURED_LIMIT_STEP = 1.5
POSTURE_JOINTS_LISTED = 3  # the joints that miss most, named in a posture message
POSTURE_MISSES_LISTED = 3  # the worst (rollout, keyframe) samples named
# A listed miss hides the same rollout's samples this close (keyframes): the listed ones are
# separate episodes, not the neighbours of one peak.
POSTURE_MISS_SEPARATION = 5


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
    warn_ctrl_miss_of_deviation: largest share of the teachings' mean deviation ``D`` that
      the original motion may miss ``θ_ref`` by on average (a taught change smaller than
      twice the motion's own error is mostly that error: E then compares noise).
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
  warn_ctrl_miss_of_deviation: float = 0.5


@dataclasses.dataclass(frozen=True)
class FixKeys:
  """The config keys a report's messages name as what to change (``None``: not named).

  Attributes:
    motor_limit: the motors' tension limit.
    posture_range: the joint ranges the postures are drawn from (and the comparison's
      waypoints are fractions of).
    waypoints: the motion's waypoints (``None``: no motion, e.g. the demo's held postures).
    f_min: the commands' lowest tension (``None``: named generically).
    teaching: what sets the teachings' size.
    body_model: the robot's body model (its CTRL plans the original motion).
  """

  motor_limit: str = "body.unit.motor_tension_limit"
  posture_range: str = "body.posture_range"
  waypoints: str | None = "experiment.motion.waypoints"
  f_min: str | None = None
  teaching: str | None = "experiment.teaching.max_force"
  body_model: str | None = "experiment.body_model"


#: The demo's held postures: drawn from body.posture_range, held by exact-model commands.
DEMO_KEYS = FixKeys(waypoints=None, f_min="experiment.f_min", teaching=None, body_model=None)
#: The comparison and the sweep (one original motion through experiment.motion.waypoints).
MOTION_KEYS = FixKeys(f_min="experiment.ctrl.f_min")
#: Wiping and drawing (an IK path through experiment.path.waypoints, a guiding teacher).
TASK_KEYS = FixKeys(waypoints="experiment.path.waypoints", f_min="experiment.ctrl.f_min",
                    teaching="experiment.guide")


def readable_ceil(x: float) -> float:
  """``x`` rounded up to a multiple of the smallest step ``{1, 2, 5} × 10^k`` that is at
  least ``x / 20`` (50 N for 500–1 000 N), so a suggestion reads as a setting."""
  if not np.isfinite(x) or x <= 0:
    return float(x)
  target = x / 20.0
  k = 10.0 ** math.floor(math.log10(target))
  step = next(m * k for m in (1.0, 2.0, 5.0, 10.0) if m * k >= target)
  return round(step * math.ceil(x / step - 1e-9), 12)  # no 3.4000000000000004


def motor_limit_suggestion(tension: np.ndarray, motor_limit: np.ndarray,
                           needed: np.ndarray | None = None, *,
                           muscle_names: Sequence[str] | None = None,
                           key: str = "body.unit.motor_tension_limit"
                           ) -> tuple[dict[str, Any], str]:
  """A motor tension limit that holds the tensions the muscles need.

  The need is the largest of the muscles' :data:`NEEDED_PERCENTILE` th percentiles of
  ``needed`` (what the commands asked for: CTRL's ``f_ref``), divided by
  :data:`AT_LIMIT_SHARE_OF_LIMIT` (so that it does not count as at the limit), rounded up
  (:func:`readable_ceil`). Where ``needed`` is not given, or asks for less than the limit
  (the pushes or a missed posture pinned the tensions, not the commands), it is
  :data:`MEASURED_LIMIT_STEP` × the measured percentile, a first step: the measured one
  bounds the need only from below, since the pinned tensions are clipped at the limit.

  Args:
    tension: ``(S, n)`` measured (finite) tensions, N.
    motor_limit: ``(n,)`` the limits, N.
    needed: ``(..., n)`` the tensions asked for, N, or ``None``.

  Returns:
    ``(entries, text)``: ``suggested_motor_tension_limit_n``, ``suggested_from``
    (``"needed"`` / ``"measured"``), ``measured_tension_p99_n`` and, with ``needed``,
    ``needed_tension_p99_n``; the text names ``key`` and the value, one line.
  """
  name = lambda i: muscle_names[i] if muscle_names else str(i)
  measured = np.percentile(tension, NEEDED_PERCENTILE, axis=0)
  entries: dict[str, Any] = {"measured_tension_p99_n": float(measured.max())}
  if needed is not None:
    need = np.asarray(needed, np.float64)
    need = need.reshape(-1, need.shape[-1])
    need = need[np.isfinite(need).all(-1)]
    if need.size:
      p = np.percentile(need, NEEDED_PERCENTILE, axis=0)
      i = int(np.argmax(p))
      entries["needed_tension_p99_n"] = float(p[i])
      if np.any(p >= AT_LIMIT_SHARE_OF_LIMIT * motor_limit):
        value = readable_ceil(p[i] / AT_LIMIT_SHARE_OF_LIMIT)
        entries.update(suggested_motor_tension_limit_n=value, suggested_from="needed")
        return entries, (f"set {key}={value:g} or more: the commands ask muscle {name(i)} for "
                         f"{p[i]:.0f} N (99th percentile of f_ref), above the "
                         f"{float(motor_limit[i]):g} N limit")
      why = (f"the commands ask for at most {p.max():.0f} N (99th percentile of f_ref, below "
             "the limit): the pushes or missed postures pin them")
  else:
    why = "what the commands asked for is not known here"
  value = readable_ceil(MEASURED_LIMIT_STEP * measured.max())
  entries.update(suggested_motor_tension_limit_n=value, suggested_from="measured")
  return entries, (f"set {key}={value:g} or more ({MEASURED_LIMIT_STEP:g} × the largest "
                   f"measured 99th percentile, {measured.max():.0f} N, which bounds the need "
                   f"only from below: pinned tensions are clipped; {why})")


def posture_misses(err: np.ndarray, joint_err: np.ndarray, judged: np.ndarray, *,
                   joint_names: Sequence[str] | None = None) -> dict[str, Any]:
  """Where the posture error is: the joints and the (rollout, keyframe) samples that miss
  most.

  Args:
    err: ``(..., T)`` ``‖θ − θ_target‖₂``, rad.
    joint_err: ``(..., T, n_joints)`` ``|θ − θ_target|`` per joint, rad.
    judged: ``(..., T)`` the samples judged (finite, no push).

  Returns:
    ``posture_error_joint_mean_deg`` (``{joint: mean |Δθ|}`` over the judged samples) and
    ``posture_misses_worst`` (up to :data:`POSTURE_MISSES_LISTED`, the worst first, each
    :data:`POSTURE_MISS_SEPARATION` keyframes from the listed ones of its rollout:
    ``rollout`` (its leading indices), ``keyframe``, ``error_deg`` and the worst ``joint``
    there with ``joint_error_deg``).
  """
  jname = lambda j: joint_names[j] if joint_names else str(j)
  per_joint = np.rad2deg(joint_err[judged].mean(0))
  e = np.where(judged, err, -np.inf)
  worst: list[dict[str, Any]] = []
  for flat in np.argsort(e, axis=None)[::-1]:
    idx = np.unravel_index(flat, e.shape)
    if len(worst) == POSTURE_MISSES_LISTED or not np.isfinite(e[idx]):
      break
    rollout, keyframe = [int(i) for i in idx[:-1]], int(idx[-1])
    if any(w["rollout"] == rollout and abs(w["keyframe"] - keyframe) < POSTURE_MISS_SEPARATION
           for w in worst):
      continue
    j = int(np.argmax(joint_err[idx]))
    worst.append({"rollout": rollout, "keyframe": keyframe,
                  "error_deg": float(np.rad2deg(e[idx])), "joint": jname(j),
                  "joint_error_deg": float(np.rad2deg(joint_err[idx][j]))})
  return {"posture_error_joint_mean_deg": {jname(j): float(v) for j, v in enumerate(per_joint)},
          "posture_misses_worst": worst}


def _posture_hint(report: dict[str, Any], keys: FixKeys, pinned: bool) -> str:
  """``worst joints …; worst samples …: check <keys>`` for a posture message (one line)."""
  joints = sorted(report["posture_error_joint_mean_deg"].items(), key=lambda kv: -kv[1])
  joints = ", ".join(f"{j} {v:.1f}°" for j, v in joints[:POSTURE_JOINTS_LISTED])
  misses = ", ".join(
      f"keyframe {w['keyframe']}{_of_rollout(w['rollout'])} {w['error_deg']:.1f}° "
      f"({w['joint']} {w['joint_error_deg']:.1f}°)" for w in report["posture_misses_worst"])
  where = f"{keys.posture_range} (postures outside what the body can hold)"
  if keys.waypoints:
    where += f" or the motion's waypoints ({keys.waypoints})"
  first = "the tensions at the motor limit may be why; " if pinned else ""
  return (f"worst joints (mean |Δθ|): {joints}; worst samples: {misses}: {first}check "
          f"{where}")


def _of_rollout(rollout: Sequence[int]) -> str:
  if not rollout:
    return ""
  return f" of rollout {rollout[0]}" if len(rollout) == 1 else f" of rollout {tuple(rollout)}"


def tendon_path_check(length: np.ndarray, length_c: np.ndarray, *,
                      muscle_names: Sequence[str] | None = None,
                      threshold_m: float = PATH_JUMP_M) -> tuple[dict[str, Any], list[str]]:
  """The recorded path lengths against C MuJoCo's at the recorded postures.

  Args:
    length: ``(..., T, n)`` the rollouts' recorded ``L``, m.
    length_c: the same shape, C MuJoCo's ``L(θ)`` at the recorded ``θ``, m.
    threshold_m: a difference above this is a jump.

  Returns:
    ``(entries, warnings)``: ``path_jumps`` (keyframes × muscles over the threshold),
    ``path_jump_max_mm``, ``path_check_threshold_mm`` and ``path_jumps_worst`` (up to
    :data:`PATH_JUMPS_LISTED`: ``rollout`` (its leading indices), ``keyframe``,
    ``muscle``, ``recorded_mm``, ``c_mm``); non-finite samples are left out.
  """
  L, Lc = np.asarray(length, np.float64), np.asarray(length_c, np.float64)
  diff = np.abs(L - Lc)
  diff = np.where(np.isfinite(diff), diff, 0.0)
  jumps = diff > threshold_m
  entries: dict[str, Any] = {"path_check_threshold_mm": threshold_m * 1e3,
                             "path_jumps": int(jumps.sum()),
                             "path_jump_max_mm": float(diff.max() * 1e3) if diff.size else 0.0}
  worst = []
  for flat in np.argsort(diff, axis=None)[::-1][:PATH_JUMPS_LISTED]:
    idx = np.unravel_index(flat, diff.shape)
    if not jumps[idx]:
      break
    muscle = muscle_names[idx[-1]] if muscle_names else int(idx[-1])
    worst.append({"rollout": [int(i) for i in idx[:-2]], "keyframe": int(idx[-2]),
                  "muscle": muscle, "recorded_mm": float(L[idx] * 1e3),
                  "c_mm": float(Lc[idx] * 1e3)})
  entries["path_jumps_worst"] = worst
  warnings = []
  if worst:
    w = worst[0]
    warnings.append(
        f"{entries['path_jumps']} path-length jump(s) > {threshold_m * 1e3:g} mm against C "
        f"MuJoCo at the same posture (worst: {w['muscle']} at keyframe {w['keyframe']} of "
        f"rollout {tuple(w['rollout'])}: {w['recorded_mm']:.1f} mm against "
        f"{w['c_mm']:.1f} mm): a tendon wrap took another path (docs/upstream_wrap.md)")
  return entries, warnings


def physics_sanity(tension: np.ndarray, motor_limit: np.ndarray | float, *, what: str,
                   theta: np.ndarray | None = None, theta_target: np.ndarray | None = None,
                   posture_samples: np.ndarray | None = None,
                   muscle_names: Sequence[str] | None = None,
                   joint_names: Sequence[str] | None = None,
                   path_length: np.ndarray | None = None,
                   path_length_c: np.ndarray | None = None,
                   needed_tension: np.ndarray | Callable[[], np.ndarray] | None = None,
                   teaching_deviation_deg: float | None = None,
                   keys: FixKeys = FixKeys(),
                   thresholds: SanityThresholds = SanityThresholds()) -> dict[str, Any]:
  """The sanity report of one set of rollouts.

  Args:
    tension: ``(..., n)`` measured muscle tensions, N (any leading sample axes).
    motor_limit: ``(n,)`` or scalar motor tension limits ``f_lim``, N.
    what: which rollouts these are (named in messages).
    theta: ``(..., T, n_joints)`` joint angles, rad, or ``None`` (the axis before the
      joints is named ``keyframe`` in messages, those before it ``rollout``).
    theta_target: the targets of ``theta``, broadcastable to it, rad.
    posture_samples: ``theta.shape[:-1]`` booleans: the samples whose posture is judged
      (e.g. those without a push: a push's deflection is the experiment, not an error);
      ``None``: all.
    muscle_names: ``(n,)`` names for the messages.
    joint_names: ``(n_joints,)`` names for the messages.
    path_length, path_length_c: ``(..., T, n)`` the recorded path lengths and C MuJoCo's
      at the recorded postures (:func:`tendon_path_check`), or ``None``.
    needed_tension: ``(..., n)`` the tensions the commands asked for (CTRL's ``f_ref``),
      N, or a function returning them (called only where a motor-limit message needs
      them: the demo recomputes its commands), or ``None``: a suggested motor limit then
      rests on the measured tensions (:func:`motor_limit_suggestion`).
    teaching_deviation_deg: the teachings' mean deviation ``D`` from these rollouts, deg
      (a protocol run's original motion), or ``None``: judges the mean posture error
      against ``thresholds.warn_ctrl_miss_of_deviation × D``.
    keys: the config keys the messages name.
    thresholds: where to fail and warn.

  Returns:
    ``{what, samples, at_limit_fraction, slack_fraction, posture_error_mean_deg,
    posture_error_max_deg, following_r2, warnings, failures}`` (JSON-ready; the posture
    entries are absent without ``theta``), with the suggestion's entries where a motor-limit
    message is given, ``posture_error_joint_mean_deg`` and ``posture_misses_worst``
    (:func:`posture_misses`) where a posture message is, and ``teaching_deviation_mean_deg``
    where ``D`` is given. Non-finite samples are left out (a NaN is reported by the
    runner's own check, with its scenario).
  """
  f = np.asarray(tension, np.float64)
  f = f.reshape(-1, f.shape[-1])
  lim = np.broadcast_to(np.asarray(motor_limit, np.float64), f.shape[-1:])
  f = f[np.isfinite(f).all(-1)]
  t = thresholds
  out: dict[str, Any] = {"what": what, "samples": int(f.shape[0])}
  warnings: list[str] = []
  failures: list[str] = []
  pinned_said = False
  if f.size:
    pinned = f >= AT_LIMIT_SHARE_OF_LIMIT * lim
    at_limit = float(np.mean(pinned))
    per_muscle = pinned.mean(0)
    slack = float(np.mean(f < SLACK_TENSION_N))
    worst = int(np.argmax(per_muscle))
    out.update(at_limit_fraction=at_limit, slack_fraction=slack,
               muscle_at_limit_max_fraction=float(per_muscle[worst]),
               muscle_at_limit_max=muscle_names[worst] if muscle_names else worst)
    pinned_said = (at_limit > t.fail_at_limit or per_muscle[worst] > t.fail_muscle_at_limit
                   or at_limit > t.warn_at_limit)
    if pinned_said:
      needed = needed_tension() if callable(needed_tension) else needed_tension
      entries, fix = motor_limit_suggestion(f, lim, needed, muscle_names=muscle_names,
                                            key=keys.motor_limit)
      out.update(entries)
    if at_limit > t.fail_at_limit:
      failures.append(f"{at_limit:.0%} of the tensions sit at the motor limit "
                      f"(> {t.fail_at_limit:.0%}): {fix}")
    elif per_muscle[worst] > t.fail_muscle_at_limit:
      failures.append(f"muscle {out['muscle_at_limit_max']} sits at the motor limit in "
                      f"{per_muscle[worst]:.0%} of the samples (> {t.fail_muscle_at_limit:.0%}): "
                      f"{fix}")
    elif at_limit > t.warn_at_limit:
      warnings.append(f"{at_limit:.1%} of the tensions at the motor limit: {fix}")
    if slack > t.fail_slack:
      failures.append(f"{slack:.0%} of the tensions are below {SLACK_TENSION_N:g} N: the "
                      f"muscles produce no force (> {t.fail_slack:.0%}): check body.mjcf's "
                      "muscle tendons and actuators (a <default> class, gear, sign) and body.unit")
    elif slack > t.warn_slack:
      taut = f" ({keys.f_min})" if keys.f_min else ""
      warnings.append(f"{slack:.0%} of the tensions slack (< {SLACK_TENSION_N:g} N): the "
                      f"commands' lowest tension f_min{taut} keeps the muscles taut, or "
                      "body.mjcf's muscle paths are slack")
  if theta is not None and theta_target is not None:
    th = np.atleast_2d(np.asarray(theta, np.float64))  # a sample axis (keyframes) at least
    tg = np.broadcast_to(np.asarray(theta_target, np.float64), th.shape)
    ok = np.isfinite(th).all(-1) & np.isfinite(tg).all(-1)
    if posture_samples is not None:
      ok &= np.broadcast_to(np.asarray(posture_samples, bool), ok.shape)
    out["posture_samples"] = int(ok.sum())
    if ok.any():
      diff = np.where(ok[..., None], th - tg, 0.0)  # (..., T, n_joints)
      err_all = np.linalg.norm(diff, axis=-1)
      err, target = err_all[ok], tg[ok]
      spread = float(np.sum((target - target.mean(0)) ** 2))
      r2 = 1.0 - float(np.sum(err ** 2)) / spread if spread > 1e-12 else float("nan")
      out.update(posture_error_mean_deg=float(np.rad2deg(err.mean())),
                 posture_error_max_deg=float(np.rad2deg(err.max())), following_r2=r2)
      mean = out["posture_error_mean_deg"]

      def hint() -> str:  # where the error is, added to the report with its message
        out.update(posture_misses(err_all, np.abs(diff), ok, joint_names=joint_names))
        return _posture_hint(out, keys, pinned_said)

      if mean > t.fail_posture_error_deg:
        failures.append(f"the arm is {mean:.1f}° off its targets on average (> "
                        f"{t.fail_posture_error_deg:g}°): it neither holds nor follows its "
                        f"commands; {hint()}")
      elif (np.isfinite(r2) and r2 < t.fail_following_r2
            and mean > t.fail_following_error_deg):
        failures.append(f"the arm does not follow its commands: R² {r2:.2f} of the postures "
                        f"against their targets (< {t.fail_following_r2:g}), mean error "
                        f"{mean:.1f}°; {hint()}")
      elif mean > t.warn_posture_error_deg:
        warnings.append(f"mean posture error {mean:.1f}° (> {t.warn_posture_error_deg:g}°); "
                        f"{hint()}")
      if teaching_deviation_deg is not None and np.isfinite(teaching_deviation_deg):
        D = float(teaching_deviation_deg)
        out["teaching_deviation_mean_deg"] = D
        if mean > t.warn_ctrl_miss_of_deviation * D:
          warnings.append(_ctrl_miss_message(mean, D, t, keys))
  if path_length is not None and path_length_c is not None:
    entries, path_warnings = tendon_path_check(path_length, path_length_c,
                                               muscle_names=muscle_names)
    out.update(entries)
    warnings += path_warnings
  out["warnings"], out["failures"] = warnings, failures
  return out


def _ctrl_miss_message(miss: float, D: float, t: SanityThresholds, keys: FixKeys) -> str:
  """The original motion's CTRL miss against the teachings' deviation ``D`` (one line)."""
  change = []
  if keys.teaching:
    change.append(f"teach larger changes ({keys.teaching})")
  if keys.body_model:
    change.append(f"make CTRL follow θ_ref (the body model: {keys.body_model}, the MAE's "
                  "training experiment.mae.*; exact is the nominal model)")
  if keys.waypoints:
    change.append(f"keep the motion where the body holds it ({keys.waypoints}, "
                  f"{keys.posture_range})")
  return (f"the original motion misses θ_ref by {miss:.2f}° on average, more than "
          f"{t.warn_ctrl_miss_of_deviation:.0%} of the teachings' mean deviation D = {D:.2f}° "
          "from it: the taught change is not much larger than the motion's own error, so E "
          "mostly compares that error (noise); " + " or ".join(change))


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
  if "teaching_deviation_mean_deg" in report:
    parts.append(f"teachings' mean deviation D {report['teaching_deviation_mean_deg']:.2f}°")
  if "path_jumps" in report:
    parts.append(f"{report['path_jumps']} path-length jumps (max |L − L_C(θ)| "
                 f"{report['path_jump_max_mm']:.2g} mm)")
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


def _why(failed: Sequence[dict[str, Any]], entry: str = "failures") -> str:
  return "; ".join(f"{r['what']}: {', '.join(r[entry])}" for r in failed)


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
  # Warnings too (a point's CTRL miss against its teachings grows along a friction axis):
  # only the first point's reports are kept whole.
  warned = [(p, [r for r in reps if r["warnings"]]) for p, reps in enumerate(point_reports)]
  warned = [(p, w) for p, w in warned if w]
  metrics["physics_check"] = list(point_reports[0]) if point_reports else []
  metrics["physics_check_points"] = [{"point": p, "failures": _why(f)} for p, f in failing]
  metrics["physics_check_point_warnings"] = [{"point": p, "warnings": _why(w, "warnings")}
                                             for p, w in warned]
  say(f"      physics check of {len(point_reports)} point(s): "
      + (f"{len(failing)} failed" if failing else "all ok")
      + (f", {len(warned)} with warnings (metrics.json physics_check_point_warnings)"
         if warned else ""))
  for p, f in failing[:10]:
    say(f"      WARNING: point {p}: {_why(f)}")
  for p, w in warned[:5]:
    say(f"      note: point {p}: {_why(w, 'warnings')}")
  if failing and len(failing) == len(point_reports):
    if fail:
      save(metrics)
      raise PhysicsSanityError(f"every sweep point fails the physics check (point 0: "
                               f"{_why(failing[0][1])}); nothing was tabulated. Check the "
                               f"MJCF {mjcf}, body.unit, the controller and the body model; "
                               "run.physics_check=warn goes on regardless")
    say("      WARNING: every point failed the physics check; going on "
        "(run.physics_check=warn): the results below may be meaningless")


def teachings_deviation(teaching_theta: np.ndarray, original_theta: np.ndarray) -> float:
  """The teachings' mean deviation ``D`` from their original motion, deg: the mean over
  teachings (finite ones) of :func:`mjx_musc.report.tables.deviation_deg`.

  Args:
    teaching_theta: ``(..., N, T, n_joints)`` (the comparison's ``(L, N, T, n_joints)``,
      each limiter setting's teachings of its original) or, where each teaching has its
      own original (a task's variations), the shape of ``original_theta``; rad.
    original_theta: ``(..., T, n_joints)`` rad.

  Returns:
    ``D`` (NaN where no teaching is finite).
  """
  th, orig = np.asarray(teaching_theta), np.asarray(original_theta)
  if th.ndim == orig.ndim:  # paired: one teaching per original
    th = th[..., None, :, :]
  D = deviation_deg(th, orig)
  D = D[np.isfinite(D)]
  return float(D.mean()) if D.size else float("nan")


def physics_reports(body: Body, *, original_tension: np.ndarray, original_theta: np.ndarray,
                    theta_ref: np.ndarray, teaching_tension: np.ndarray,
                    original_path_length: np.ndarray | None = None,
                    teaching_theta: np.ndarray | None = None,
                    teaching_path_length: np.ndarray | None = None,
                    f_ref: np.ndarray | None = None, keys: FixKeys = MOTION_KEYS,
                    thresholds: SanityThresholds = SanityThresholds()
                    ) -> list[dict[str, Any]]:
  """The physics check of a protocol run (comparison, sweep point, task): the original
  motion against ``θ_ref`` (and, with ``teaching_theta``, its miss against the teachings'
  mean deviation ``D``, :func:`teachings_deviation`), the teachings' tensions, and where
  given the recorded path lengths against C MuJoCo's at the recorded postures
  (:func:`tendon_path_check`).

  Args:
    original_tension: ``(..., T, n)`` N; original_theta: ``(..., T, n_joints)`` rad.
    theta_ref: ``(T, n_joints)`` rad; teaching_tension: ``(..., T, n)`` N.
    original_path_length, teaching_path_length: ``(..., T, n)`` m, or ``None``;
    teaching_theta: ``(..., N, T, n_joints)`` rad (or, one teaching per original, the
      shape of ``original_theta``), or ``None``.
    f_ref: ``(T, n)`` CTRL's tensions of the original motion, N (what a suggested motor
      limit must hold), or ``None``.
    keys: the config keys the messages name (:data:`MOTION_KEYS`, :data:`TASK_KEYS`).
  """
  limit, names = body.unit["motor_tension_limit"], body.spec.muscle_names
  common = dict(muscle_names=names, joint_names=body.spec.joint_names, keys=keys,
                thresholds=thresholds)
  D = (teachings_deviation(teaching_theta, original_theta) if teaching_theta is not None
       else None)

  def paths(length, theta):
    if length is None or theta is None:
      return {}
    from mjx_musc.sim import reference  # the C oracle (the runner imported the sim layer)
    return {"path_length": length, "path_length_c": reference.path_lengths(body, theta)}

  # The teachings' tensions are pushed: what they needed is not known (f_ref is not it).
  return [physics_sanity(original_tension, limit, what="original motion",
                         theta=original_theta, theta_target=theta_ref, needed_tension=f_ref,
                         teaching_deviation_deg=D, **common,
                         **paths(original_path_length, original_theta)),
          physics_sanity(teaching_tension, limit, what="teachings", **common,
                         **paths(teaching_path_length, teaching_theta))]
