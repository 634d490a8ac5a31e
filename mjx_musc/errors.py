"""Errors raised by mjx_musc with the offending field, file or scenario named."""

from __future__ import annotations

from collections.abc import Sequence


class ConfigError(ValueError):
  """Bad configuration or input: the message names the field or file at fault."""


class NonFiniteRolloutError(FloatingPointError):
  """A rollout produced NaN/inf; ``scenarios`` lists the batch indices that did."""

  def __init__(self, scenarios: Sequence[int], signals: Sequence[str], context: str = ""):
    self.scenarios = list(map(int, scenarios))
    self.signals = list(signals)
    shown = ", ".join(map(str, self.scenarios[:10])) + (", ..." if len(self.scenarios) > 10 else "")
    where = f" in {context}" if context else ""
    super().__init__(f"non-finite values{where}: {len(self.scenarios)} scenario(s) "
                     f"[{shown}] in signals {sorted(set(self.signals))}")


class PhysicsSanityError(RuntimeError):
  """The simulated body does nothing meaningful (muscles without force, tensions at the
  motor limit, an arm that does not follow its commands): :mod:`mjx_musc.report.sanity`."""
