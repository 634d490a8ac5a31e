"""The analysis notebooks (``notebooks/*.ipynb``): executed on small real results, paired
with their jupytext percent scripts, stored without outputs.

The results come from ``notebooks/make_small_results.py`` once for the test session, run
in a test process (the same overrides and run functions as its ``mjx-musc`` commands): a
comparison with a tiny MAE — test_comparison.py's trained-MAE run, the same run, made by
whichever file needs it first (``small_configs.shared_small_results``) — and a 2 × 2 sweep
that loads that MAE. Each notebook then runs in a fresh ``python3`` kernel of
this Python with its environment variables pointing at them, and must write its figures.

Needs the ``notebooks`` extra (``pip install -e '.[notebooks]'``); without it the tests
fail saying so, they are never skipped.
"""

from __future__ import annotations

import importlib
import pathlib
from types import ModuleType

import pytest

from mjx_musc.runners.registry import check_override_keys
import small_configs  # tests/ is on sys.path
from cli_helpers import env as cli_env

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
PNG = b"\x89PNG\r\n\x1a\n"
#: Each notebook's environment variable for its run, and the figures it must write.
CASES = {
    "comparison_analysis": ("MJX_MUSC_RUN", "comparison", [
        "comparison_E_bars", "comparison_error_series_mean", "comparison_error_series_teaching",
        "comparison_teaching_joint_angles", "teaching0_joint_angles", "teaching0_error_series",
        "teaching0_external_force", "teaching0_tensions", "teaching0_compensation_terms"]),
    "sweep_analysis": ("MJX_MUSC_SWEEP_RUN", "sweep", [
        "sweep_E_vs_controller.limiter.f_max", "sweep_E_vs_controller.stiffness",
        "sweep_E_heatmap", "sweep_E_heatmap_vs_NONE", "sweep_point0_E_vs_n_teachings"]),
    "mae_diagnostics": ("MJX_MUSC_MAE_RUN", "comparison", [
        "mae_loss_curves", "mae_workspace_shoulder_flex_elbow_flex",
        "mae_workspace_shoulder_abd_shoulder_rot", "mae_est_by_joint_random",
        "mae_est_by_joint_test"]),
}


def _need(module: str) -> ModuleType:
  try:
    return importlib.import_module(module)
  except ImportError as e:
    pytest.fail(f"{module} is not installed ({e}): the notebook tests need the notebooks "
                "extra, `pip install -e '.[notebooks]'` (jupytext, nbclient, ipykernel)",
                pytrace=False)


def _script() -> ModuleType:
  return small_configs.small_results_script()


@pytest.fixture(scope="module")
def small_results(tmp_path_factory) -> dict[str, pathlib.Path]:
  for module in ("nbformat", "nbclient", "ipykernel", "jupytext"):
    _need(module)  # fail before minutes of runs
  return small_configs.shared_small_results(tmp_path_factory)  # test_comparison's run too


@pytest.mark.parametrize("name", list(CASES))
def test_notebook_executes_and_writes_its_figures(name, small_results, tmp_path):
  nbformat, nbclient = _need("nbformat"), _need("nbclient")
  variable, run, figures = CASES[name]
  out = tmp_path / "figures"
  nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
  env = {**cli_env(), variable: str(small_results[run]), "MJX_MUSC_FIGURES": str(out)}
  client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                   resources={"metadata": {"path": str(NOTEBOOKS)}})
  client.execute(env=env)  # raises CellExecutionError (with the traceback) on any error
  nbformat.write(nb, tmp_path / f"{name}.executed.ipynb")  # for a look after a failure
  for stem in figures:
    png = out / f"{stem}.png"
    wrote = sorted(p.name for p in out.iterdir())
    assert png.is_file(), f"{name} did not write {png.name} (wrote {wrote})"
    data = png.read_bytes()
    assert data[:8] == PNG and len(data) > 5000, png
  shown = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
           if "image/png" in o.get("data", {})]
  assert len(shown) >= len(figures)  # analysis.show displayed them in the notebook
  # Nothing was written into the runs (complete run directories are never rewritten).
  assert not list(small_results[run].glob("*.analysis"))


@pytest.mark.parametrize("name", list(CASES))
def test_ipynb_and_percent_script_are_in_sync_and_stripped(name):
  jupytext = _need("jupytext")
  ipynb, script = NOTEBOOKS / f"{name}.ipynb", NOTEBOOKS / f"{name}.py"
  a, b = jupytext.read(ipynb), jupytext.read(script)
  cells = lambda nb: [(c.cell_type, c.source) for c in nb.cells]
  assert cells(a) == cells(b), f"{ipynb.name} and {script.name} differ: `jupytext --sync {ipynb}`"
  for nb in (a, b):
    assert nb.metadata["jupytext"]["formats"] == "ipynb,py:percent"
    assert nb.metadata["kernelspec"]["name"] == "python3"
  assert script.read_text().splitlines()[0] == "# ---"  # the percent script's header
  for cell in a.cells:
    if cell.cell_type == "code":
      assert cell.get("outputs") == [] and cell.get("execution_count") is None, (
          f"{ipynb.name} holds outputs: store it stripped (`jupyter nbconvert "
          f"--clear-output --inplace {ipynb}`)")
  assert "analysis.run_from_env(" in script.read_text()  # its input comes from the env


def test_small_results_are_valid_mjx_musc_commands(tmp_path):
  """The script's CLI mode passes these overrides to ``mjx-musc``: every key exists."""
  for overrides in _script().run_overrides(tmp_path).values():
    check_override_keys(overrides)
