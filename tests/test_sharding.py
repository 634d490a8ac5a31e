"""Rollouts sharded over several local devices equal the single-device rollouts.

Runs in a subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (four
CPU devices; the flag must be set before JAX starts). The batch axis of every chunk is
sharded with a ``NamedSharding`` over the four devices
(:func:`mjx_musc.sim.simulate.batch_rollout_chunks`); the same chunks on one device must
give the same recordings. The comparison protocol runs every rollout through this
function with these signals (:func:`mjx_musc.protocol.teaching.sweep_teach_and_reproduce`).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from cli_helpers import JAX_CACHE, ROOT, env

SCRIPT = textwrap.dedent("""
    import jax, numpy as np
    jax.config.update("jax_compilation_cache_dir", %(cache)r)
    import mjx_musc as mm
    from mjx_musc.model import scenarios
    from mjx_musc.protocol import teaching
    from mjx_musc.sim import simulate
    assert jax.local_device_count() == 4, jax.devices()
    body = mm.load_body()
    params = mm.sim_params(body)
    B, T = 10, 2
    sc = scenarios.random_push_scenarios(jax.random.PRNGKey(3), body, params, B, T,
                                         max_force=40.0)
    spec = mm.rollout_spec(body, T)
    pb = mm.broadcast_params(params, B)
    keep = teaching.TEACHING_SIGNALS  # the protocol's program (teaching and reproduction)
    four = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=8, keep=keep)
    one = simulate.batch_rollout_chunks(body, pb, sc, spec, chunk=8, keep=keep,
                                        devices=jax.devices()[:1])
    for k in keep:
      b = one[k]
      np.testing.assert_allclose(four[k], b, rtol=1e-3, atol=3e-4 * max(1.0, np.abs(b).max()))
    print("rollouts", max(float(np.abs(four[k] - one[k]).max()) for k in keep))

""")


@pytest.mark.slow  # a subprocess with 4 host devices compiles the sharded programs (~100 s on 2 cores)
def test_four_devices_equal_one_device():
  e = env()
  e["XLA_FLAGS"] = (e.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()
  code = SCRIPT % {"cache": str(JAX_CACHE)}
  out = subprocess.run([sys.executable, "-c", code], env=e, cwd=ROOT, capture_output=True,
                       text=True, timeout=900)
  assert out.returncode == 0, out.stdout + out.stderr
  assert "rollouts" in out.stdout
