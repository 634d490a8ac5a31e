"""Rollouts sharded over several local devices equal the single-device rollouts.

Runs in a subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (four
CPU devices; the flag must be set before JAX starts). The batch axis of every chunk is
sharded with a ``NamedSharding`` over the four devices
(:func:`mjx_musc.simulate.batch_rollout_chunks`); the same chunks on one device must
give the same recordings, and the whole comparison protocol the same ``E``.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

from cli_helpers import ROOT, env

SCRIPT = textwrap.dedent("""
    import jax, numpy as np
    jax.config.update("jax_compilation_cache_dir", %(cache)r)
    import mjx_musc as mm
    from mjx_musc import compensation, scenarios, simulate, teaching
    assert jax.local_device_count() == 4, jax.devices()
    body = mm.load_body()
    params = mm.sim_params(body)
    B, T = 10, 3
    sc = scenarios.random_push_scenarios(jax.random.PRNGKey(3), body, params, B, T,
                                         max_force=40.0)
    spec = mm.rollout_spec(body, T)
    pb = mm.broadcast_params(params, B)
    keep = ("theta", "tension", "l")
    four = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=8, keep=keep)
    one = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=8, keep=keep,
                                        devices=jax.devices()[:1])
    for k in keep:
      b = one[k]
      np.testing.assert_allclose(four[k], b, rtol=1e-3, atol=3e-4 * max(1.0, np.abs(b).max()))
    print("rollouts", max(float(np.abs(four[k] - one[k]).max()) for k in keep))

    # The protocol: the exact body model, 2 teachings, limiter off and on, 3 methods.
    nominal = mm.sim_params(body, realism=mm.RealismConfig(enabled=False))
    model = teaching.exact_body_model(body, nominal, reg=1e-8)
    theta_ref = np.repeat(scenarios.random_postures(jax.random.PRNGKey(1), body, 1), 3, 0)
    pushes = scenarios.sample_pushes(jax.random.split(jax.random.PRNGKey(2), 2), 0.6, 30.0,
                                     n_pushes=1, duration=(0.3, 0.6))
    methods = compensation.get_methods(["ALL", "W-E", "NONE"])
    run = lambda devices: teaching.teach_and_reproduce(
        body, params, nominal, model, theta_ref, pushes, methods, key=jax.random.PRNGKey(4),
        spec=spec, chunk=8, devices=devices)
    e4, e1 = run(None).error.E, run(jax.devices()[:1]).error.E
    np.testing.assert_allclose(e4, e1, rtol=1e-3, atol=1e-3)
    print("E", float(np.abs(e4 - e1).max()), e4.shape)
""")


def test_four_devices_equal_one_device():
  e = env()
  e["XLA_FLAGS"] = (e.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()
  code = SCRIPT % {"cache": str(ROOT / ".jax_cache")}
  out = subprocess.run([sys.executable, "-c", code], env=e, cwd=ROOT, capture_output=True,
                       text=True, timeout=900)
  assert out.returncode == 0, out.stdout + out.stderr
  assert "rollouts" in out.stdout and "E" in out.stdout
