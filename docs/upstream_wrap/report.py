"""MJX float32 sphere wrap flips to the far side near grazing (mujoco-mjx 3.17.0).

Standalone (mujoco, mujoco-mjx, jax only): ``python report.py [N] [half_width_rad]``.

Sweeps the hinge of ``wrap_flip.xml`` over N angles within ±half_width of the angle where
the tendon's straight segment grazes the sphere (found in C MuJoCo by bisection), and
compares ``mjx.tendon``'s ``ten_length`` (float32, one ``jit(vmap)`` call of N postures)
with ``mj_fwdPosition``. C's length is continuous there (the wrap starts with a zero
arc); MJX's jumps by ~92 mm at some angles: the near winding is rejected by
``support._is_intersect`` (the two tangent segments are nearly collinear, so ``det`` and
``a - 1`` are below float32 rounding) and the far winding around the sphere is taken.
Which angles flip depends on XLA's rounding (batch size, device).
"""
import pathlib
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

N = int(sys.argv[1]) if len(sys.argv) > 1 else 4096
HALF = float(sys.argv[2]) if len(sys.argv) > 2 else 2e-4
m = mujoco.MjModel.from_xml_path(str(pathlib.Path(__file__).with_name("wrap_flip.xml")))
d = mujoco.MjData(m)


def c_length(a: float) -> tuple[float, int]:
  d.qpos[0] = a
  mujoco.mj_fwdPosition(m, d)
  return d.ten_length[0], d.ten_wrapnum[0]


lo, hi = 0.0, 0.2  # no wrap at lo, wrap at hi
for _ in range(60):
  mid = 0.5 * (lo + hi)
  lo, hi = (mid, hi) if c_length(mid)[1] == 2 else (lo, mid)
graze = 0.5 * (lo + hi)
angles = graze + np.linspace(-HALF, HALF, N)
Lc = np.array([c_length(a)[0] for a in angles])

mx = mjx.put_model(m)


def length(q):
  dx = mjx.make_data(mx).replace(qpos=q)
  dx = mjx.tendon(mx, mjx.com_pos(mx, mjx.kinematics(mx, dx)))
  return dx.ten_length[0]


Lj = np.asarray(jax.jit(jax.vmap(length))(jnp.asarray(angles[:, None], jnp.float32)))
err = np.abs(Lj - Lc)
print(f"mujoco {mujoco.__version__}, jax {jax.__version__} on {jax.devices()[0]}; grazing at "
      f"{graze:.9f} rad; {N} angles within ±{HALF:g} rad")
print(f"C length {Lc.min() * 1e3:.4f} … {Lc.max() * 1e3:.4f} mm; "
      f"max |MJX − C| = {err.max() * 1e3:.3f} mm; angles off by > 1 mm: {(err > 1e-3).sum()}")
if (err > 1e-3).any():
  i = int(np.argmax(err))
  print(f"worst: hinge {angles[i]:.9f} rad: MJX {Lj[i] * 1e3:.3f} mm, C {Lc[i] * 1e3:.3f} mm")
