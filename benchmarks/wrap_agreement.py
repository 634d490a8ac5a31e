#!/usr/bin/env python
"""MJX tendon lengths and moment arms against C MuJoCo at random postures, per wrap.

For each body, ``--postures`` random postures uniform in its posture range
(``body.spec.posture_low/high``, the range the protocol draws from; other ``qpos`` at
``qpos0``): ``ten_length`` and ``ten_J`` from MJX on the JAX device in the default float
precision (one jitted ``vmap`` program of ``--chunk`` postures, compiled once) against
``mj_fwdPosition`` in C MuJoCo (float64). Each wrap implementation is a program of its
own, traced with it in place:

* ``robust``: the project's :func:`mjx_musc.sim.wrap.wrap_circle` (what every rollout uses);
* ``upstream``: MJX 3.17.0's own ``support.wrap_circle`` (``--upstream``), for the flaw.

Printed and written (``--json``): per body and implementation, the largest
``|L_mjx − L_c|`` (m) and ``|J_mjx − J_c|`` (m/rad), the number of postures with a tendon
off by more than 1e-4 m and 1 mm, and which tendons. ``--flips-out`` saves the postures
where the upstream wrap is off by more than ``--flip-tol`` and C MuJoCo's length is
continuous (:func:`c_jump_near` < 1 mm) as an NPZ (no pickle): the reproduction that
``tests/test_wrap.py`` replays. Where MJX is off at a discontinuity of C's own model (a
sidesite's side, two windings of equal goodness: C jumps there too, by as much), float32
inputs move the jump by ~1e-4 rad; those postures are counted (``at_c_discontinuity``)
and left out of the goal. Goal (issue 32): robust ≤ 1e-4 m on
≥ 10⁶ postures of each body.

Examples::

  python benchmarks/wrap_agreement.py --postures 1000000 --upstream \\
      --json docs/benchmarks/wrap_agreement_cpu2.json --flips-out tests/assets/wrap_flips.npz
  python benchmarks/wrap_agreement.py --postures 4096 --chunk 1024      # quick check
"""

from __future__ import annotations

import argparse
import collections
import pathlib
import sys
import time
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

from benchmarks.common import cpu_name, package_versions, write_results  # noqa: E402

#: The bodies measured by default: the packaged arm and the BYO worked example.
BODIES = {"arm": {}, "planar_arm": {"mjcf": str(ROOT / "tests" / "assets" / "planar_arm.xml"),
                                    "force_site": "fingertip",
                                    "record_sites": ["wrist", "fingertip"]}}
GOAL_M = 1e-4


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--postures", type=int, default=1_000_000, help="random postures per body")
  p.add_argument("--chunk", type=int, default=65536, help="postures per MJX call (one program)")
  p.add_argument("--bodies", nargs="+", default=list(BODIES), choices=list(BODIES))
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--upstream", action="store_true", help="also measure MJX's own wrap_circle")
  p.add_argument("--flip-tol", type=float, default=1e-3,
                 help="upstream error (m) that counts as a flip for --flips-out")
  p.add_argument("--flips-out", type=pathlib.Path, default=None)
  p.add_argument("--json", type=pathlib.Path, default=None)
  args = p.parse_args(argv)
  if args.postures < 1 or args.chunk < 1:
    p.error("--postures and --chunk must be positive")
  return args


def random_qpos(body: Any, n: int, seed: int) -> Any:
  """``(n, nq)`` postures uniform in the body's posture range, the rest at ``qpos0``."""
  import numpy as np
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  theta = lo + (hi - lo) * np.random.default_rng(seed).random((n, lo.size))
  q = np.tile(body.mj_model.qpos0, (n, 1))
  q[:, np.asarray(body.spec.qpos_adr)] = theta
  return q


def c_tendons(m: Any, qpos: Any) -> tuple[Any, Any]:
  """C MuJoCo's ``(ten_length (n, ntendon), ten_J (n, ntendon, nv))`` at ``qpos``."""
  import mujoco
  import numpy as np
  d = mujoco.MjData(m)
  n = qpos.shape[0]
  L = np.empty((n, m.ntendon))
  J = np.empty((n, m.ntendon, m.nv))
  for i in range(n):
    d.qpos[:] = qpos[i]
    mujoco.mj_fwdPosition(m, d)
    L[i] = d.ten_length
    mujoco.mju_sparse2dense(J[i], d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
  return L, J


def c_jump_near(m: Any, qpos: Any, qpos_adr: Any, tendon: int, *, radius: float = 1e-4,
                samples: int = 256, seed: int = 0) -> float:
  """The largest change of C MuJoCo's length of ``tendon`` within ``±radius`` rad of
  ``qpos`` (``samples`` random postures), m: ≥ 1 mm marks a discontinuity of the model
  itself (a sidesite's side or two windings of equal goodness), where C jumps too."""
  import numpy as np
  rng = np.random.default_rng(seed)
  near = np.repeat(qpos[None], samples, 0)
  near[:, qpos_adr] += radius * (2 * rng.random((samples, len(qpos_adr))) - 1)
  L, _ = c_tendons(m, np.concatenate([qpos[None], near]))
  return float(np.abs(L[1:, tendon] - L[0, tendon]).max())


def mjx_tendons_program(body: Any) -> Any:
  """The jitted ``qpos (B, nq) → (ten_length, ten_J)`` of MJX, traced on first call."""
  import jax
  from mujoco import mjx
  mx = body.mjx_model

  def one(q):
    d = mjx.make_data(mx).replace(qpos=q)
    d = mjx.tendon(mx, mjx.com_pos(mx, mjx.kinematics(mx, d)))
    return d.ten_length, d._impl.ten_J

  return jax.jit(jax.vmap(one))


def mjx_tendons(program: Any, qpos: Any, chunk: int) -> tuple[Any, Any]:
  """Run ``program`` over ``qpos`` in chunks of ``chunk`` (the last one padded)."""
  import jax.numpy as jnp
  import numpy as np
  n = qpos.shape[0]
  Ls, Js = [], []
  for s in range(0, n, chunk):
    q = qpos[s:s + chunk]
    pad = chunk - q.shape[0]
    if pad:
      q = np.concatenate([q, np.repeat(q[-1:], pad, 0)])
    L, J = program(jnp.asarray(q, jnp.float32))
    Ls.append(np.asarray(L, np.float64)[:chunk - pad])
    Js.append(np.asarray(J, np.float64)[:chunk - pad])
  return np.concatenate(Ls), np.concatenate(Js)


def compare(name: str, impl: str, body: Any, qpos: Any, L: Any, J: Any, Lc: Any, Jc: Any,
            seconds: float) -> dict[str, Any]:
  """One row: the largest errors and how many postures are off, by tendon."""
  import numpy as np
  m = body.mj_model
  dl = np.abs(L - Lc)
  dj = np.abs(J - Jc).max(-1)
  names = [m.tendon(i).name for i in range(m.ntendon)]
  worst = np.unravel_index(np.argmax(dl), dl.shape)
  over = {tol: dl.max(1) > tol for tol in (GOAL_M, 1e-3)}
  tendons = collections.Counter(names[j] for j in np.nonzero(dl > GOAL_M)[1])
  # Where MJX is off, is C itself discontinuous there (a jump of the model, not of MJX)?
  off = np.nonzero(over[GOAL_M])[0]
  qadr = np.asarray(body.spec.qpos_adr)
  at_c_jump = [c_jump_near(m, qpos[i], qadr, int(np.argmax(dl[i]))) >= 1e-3 for i in off[:64]]
  continuous = np.ones(L.shape[0], bool)
  continuous[off[:64][np.asarray(at_c_jump, bool)]] = False
  row = dict(body=name, wrap=impl, postures=int(L.shape[0]), max_length_error_m=float(dl.max()),
             max_length_error_where_c_continuous_m=float(dl[continuous].max()),
             max_moment_error_m=float(dj.max()),
             postures_over_0_1mm=int(over[GOAL_M].sum()), postures_over_1mm=int(over[1e-3].sum()),
             tendons_over_0_1mm=dict(tendons.most_common()),
             worst=dict(tendon=names[worst[1]], mjx_m=float(L[worst]), c_m=float(Lc[worst]),
                        posture=int(worst[0])),
             checked_for_c_jump=len(at_c_jump), at_c_discontinuity=int(sum(at_c_jump)),
             mjx_seconds=round(seconds, 2), max_error_within_goal=bool(dl.max() <= GOAL_M),
             # the goal where C MuJoCo's own model is continuous
             meets_goal=bool(len(off) <= len(at_c_jump) and all(at_c_jump)))
  print(f"{name:>10} {impl:>8}: max |ΔL| {dl.max() * 1e3:9.5f} mm, max |ΔJ| "
        f"{dj.max() * 1e3:8.5f} mm/rad; postures > 1e-4 m: {row['postures_over_0_1mm']:>5}, "
        f"> 1 mm: {row['postures_over_1mm']:>5} of {L.shape[0]} "
        f"({dict(tendons.most_common(4))}); MJX {seconds:.1f} s")
  if len(at_c_jump):
    print(f"{'':>20}of {len(at_c_jump)} checked, {sum(at_c_jump)} sit where C MuJoCo itself jumps "
          f"by ≥ 1 mm within ±1e-4 rad (a discontinuity of the model)")
  return row


def main(argv: list[str] | None = None) -> int:
  args = parse_args(argv)
  from mjx_musc import runtime
  runtime.configure()
  import jax
  import numpy as np
  import mjx_musc as mm
  from mjx_musc.sim import wrap

  rows: list[dict[str, Any]] = []
  flips: dict[str, list[Any]] = collections.defaultdict(list)
  for name in args.bodies:
    body = mm.load_body(mm.BodyConfig(**BODIES[name]))
    qpos = random_qpos(body, args.postures, args.seed)
    t0 = time.perf_counter()
    Lc, Jc = c_tendons(body.mj_model, qpos)
    print(f"{name}: C MuJoCo {qpos.shape[0]} postures in {time.perf_counter() - t0:.1f} s")
    impls = ["robust"] + (["upstream"] if args.upstream else [])
    for impl in impls:
      if impl == "upstream":
        with wrap.upstream():  # traced (on its first call) with MJX's own function
          program = mjx_tendons_program(body)
          t0 = time.perf_counter()
          L, J = mjx_tendons(program, qpos, args.chunk)
      else:
        program = mjx_tendons_program(body)
        t0 = time.perf_counter()
        L, J = mjx_tendons(program, qpos, args.chunk)
      rows.append(compare(name, impl, body, qpos, L, J, Lc, Jc, time.perf_counter() - t0))
      if impl == "upstream":
        bad = np.nonzero(np.abs(L - Lc).max(1) > args.flip_tol)[0]
        qadr = np.asarray(body.spec.qpos_adr)
        for i in bad:
          j = int(np.argmax(np.abs(L[i] - Lc[i])))
          if c_jump_near(body.mj_model, qpos[i], qadr, j) >= 1e-3:
            continue  # C jumps there too: the model's discontinuity, not MJX's flip
          flips["body"].append(name)
          flips["qpos"].append(qpos[i])
          flips["tendon"].append(body.mj_model.tendon(j).name)
          flips["length_c"].append(Lc[i, j])
          flips["length_upstream"].append(L[i, j])
  results = dict(goal_m=GOAL_M, chunk=args.chunk, seed=args.seed,
                 device=str(jax.devices()[0]), platform=jax.default_backend(), cpu=cpu_name(),
                 date=time.strftime("%Y-%m-%d"), versions=package_versions(), rows=rows)
  if args.json:
    write_results(args.json, results)
  if args.flips_out is not None and flips:
    args.flips_out.parent.mkdir(parents=True, exist_ok=True)
    nq = max(len(q) for q in flips["qpos"])
    qpos = np.array([np.pad(q, (0, nq - len(q)), constant_values=np.nan) for q in flips["qpos"]])
    np.savez(args.flips_out, body=np.array(flips["body"]), qpos=qpos,
             tendon=np.array(flips["tendon"]), length_c=np.array(flips["length_c"]),
             length_upstream=np.array(flips["length_upstream"]),
             chunk=np.array(args.chunk), device=np.array(str(jax.devices()[0])))
    print(f"{len(flips['body'])} upstream flips written to {args.flips_out}")
  ok = all(r["meets_goal"] for r in rows if r["wrap"] == "robust")
  print("robust wrap within 1e-4 m of C wherever C's model is continuous" if ok
        else "robust wrap MISSES 1e-4 m where C's model is continuous")
  return 0 if ok else 1


if __name__ == "__main__":
  sys.exit(main())
