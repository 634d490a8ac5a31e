"""Run directories: one directory per run, written atomically, marked complete last.

Layout of a run directory (the demo's; other experiments add their own files)::

  config.yaml     resolved config (every field)          overrides.yaml  CLI overrides
  versions.json   python, jax, mujoco, ... , device      seed            the PRNG seed
  recording.npz   keyframe-rate signals (no pickle)      scenarios.npz   scenario inputs
  metrics.json    per-run and per-scenario metrics       summary.csv     one row per scenario
  *.png           figures
  COMPLETE        written last: the run finished and every file above is whole
  FAILED          written instead when the run failed: the error message

Every file is written to a temporary name in the same directory and renamed into place,
so a reader never sees a half-written file. A directory without ``COMPLETE`` is not a
finished run. A directory holding ``COMPLETE`` is never written into again.

Resuming (``run.resume=true``, e.g. an interrupted ``mjx-musc -m`` sweep rerun with the same
command): a run whose directory already holds the same run, complete, is skipped
(:func:`completed_run`); a partial run there is emptied and run again
(:func:`prepare_run_dir`). :func:`sweep_jobs` lists the job directories of a sweep.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import io
import json
import math
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from importlib import metadata
from typing import Any, NamedTuple

import numpy as np

from mjx_musc.errors import ConfigError

COMPLETE = "COMPLETE"
FAILED = "FAILED"
CONFIG = "config.yaml"
VERSION_PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax", "numpy",
                    "hydra-core", "omegaconf", "matplotlib", "mjx_musc")


class RunDirError(ConfigError):
  """The run directory cannot be used (holds a completed run, is not a run, ...)."""


# ---------------------------------------------------------------------------- atomic IO


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> pathlib.Path:
  """Write ``data`` to ``path`` through a temporary file in the same directory + rename."""
  path = pathlib.Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
  try:
    with os.fdopen(fd, "wb") as f:
      f.write(data)
      f.flush()
      os.fsync(f.fileno())
    os.replace(tmp, path)
  except BaseException:
    with contextlib.suppress(OSError):
      os.unlink(tmp)
    raise
  return path


def atomic_write_dir(path: str | os.PathLike, write: Callable[[pathlib.Path], None], *,
                     overwrite: bool = False, what: str = "directory") -> pathlib.Path:
  """Build a directory with ``write(tmp)`` under a temporary name beside ``path`` and rename
  it into place, so a reader never sees half of it (checkpoints); an existing ``path`` is
  replaced only with ``overwrite``, and put back if the rename fails.

  Raises:
    ConfigError: ``path`` exists and ``overwrite`` is false (naming ``what``).
  """
  path = pathlib.Path(path).expanduser().resolve()
  if path.exists() and not overwrite:
    raise ConfigError(f"{what} {path} exists (pass overwrite=True to replace it)")
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
  try:
    write(tmp)
    if path.exists():
      old = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old",
                                          dir=path.parent))
      os.replace(path, old / "x")
      try:
        os.replace(tmp, path)
      except BaseException:
        os.replace(old / "x", path)  # put the old one back
        shutil.rmtree(old, ignore_errors=True)
        raise
      shutil.rmtree(old, ignore_errors=True)
    else:
      os.replace(tmp, path)
  except BaseException:
    shutil.rmtree(tmp, ignore_errors=True)
    raise
  return path


def read_checkpoint_header(path: str | os.PathLike, *, what: str, header: str, state: str,
                           fmt: str, written_by: str, article: str = "a") -> dict[str, Any]:
  """The JSON header of a checkpoint directory (``path/<header>`` beside ``path/<state>/``,
  as :func:`atomic_write_dir` leaves them), checked: it exists, is one, has format ``fmt``.

  Raises:
    ConfigError: naming ``what`` and ``path``.
  """
  path = pathlib.Path(path).expanduser().resolve()
  if not path.exists():
    raise ConfigError(f"{what} {path} does not exist")
  header_file = path / header
  if not path.is_dir() or not header_file.is_file() or not (path / state).is_dir():
    raise ConfigError(f"{path} is not {article} {what} (expected {header} and {state}/ written by "
                      f"{written_by})")
  try:
    data = json.loads(header_file.read_text())
  except (OSError, json.JSONDecodeError) as e:
    raise ConfigError(f"{what} {path}: unreadable {header}: {e}") from e
  if not isinstance(data, dict) or data.get("format") != fmt:
    raise ConfigError(f"{what} {path}: {header} format "
                      f"{data.get('format') if isinstance(data, dict) else None!r}, expected "
                      f"{fmt!r}")
  return data


def atomic_write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
  """Write UTF-8 ``text`` atomically."""
  return atomic_write_bytes(path, text.encode("utf-8"))


def _jsonable(obj: Any) -> Any:
  """Plain JSON values: numpy scalars/arrays → Python, NaN/inf → ``None``."""
  if isinstance(obj, Mapping):
    return {str(k): _jsonable(v) for k, v in obj.items()}
  if isinstance(obj, (list, tuple)):
    return [_jsonable(v) for v in obj]
  if isinstance(obj, np.ndarray):
    return _jsonable(obj.tolist())
  if isinstance(obj, (np.bool_, bool)):
    return bool(obj)
  if isinstance(obj, (np.integer, int)):
    return int(obj)
  if isinstance(obj, (np.floating, float)):
    return float(obj) if math.isfinite(float(obj)) else None
  if isinstance(obj, pathlib.PurePath):
    return str(obj)
  return obj


def write_json(path: str | os.PathLike, obj: Any) -> pathlib.Path:
  """Write ``obj`` as indented JSON atomically (NaN/inf become ``null``)."""
  text = json.dumps(_jsonable(obj), indent=2, allow_nan=False, ensure_ascii=False)
  return atomic_write_text(path, text + "\n")


def write_csv(path: str | os.PathLike, rows: Sequence[Mapping[str, Any]]) -> pathlib.Path:
  """Write rows of equal keys as CSV with a header, atomically."""
  buf = io.StringIO()
  if rows:
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
      writer.writerow({k: _csv_value(v) for k, v in row.items()})
  return atomic_write_text(path, buf.getvalue())


def _csv_value(v: Any) -> Any:
  v = _jsonable(v)
  if isinstance(v, float):
    return f"{v:.6g}"
  return "" if v is None else v


def save_npz(path: str | os.PathLike, arrays: Mapping[str, Any]) -> pathlib.Path:
  """Save plain numeric/string arrays as an NPZ, atomically (never pickled).

  Uncompressed: the arrays are float rollouts, which zlib shrinks by ~18 % at ~35× the
  time (the main job's arrays at 4 096 teachings: ~15 s of its table stage compressed,
  measured on arrays of that size on 2 cores, 2026-12-22).

  Raises:
    ValueError: if an array has ``object`` dtype (it would need pickle).
  """
  plain = {}
  for name, value in arrays.items():
    a = np.asarray(value)
    if a.dtype == object:
      raise ValueError(f"{path}: array {name!r} has object dtype (NPZ files here hold plain "
                       "arrays only)")
    plain[name] = a
  buf = io.BytesIO()
  np.savez(buf, **plain)
  return atomic_write_bytes(path, buf.getvalue())


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
  """Load every array of an NPZ file (``allow_pickle=False``)."""
  with np.load(pathlib.Path(path), allow_pickle=False) as f:
    return {k: f[k] for k in f.files}


# ----------------------------------------------------------------------------- versions


def _git_commit() -> str | None:
  root = pathlib.Path(__file__).resolve().parents[1]
  if not (root / ".git").exists():
    return None
  try:
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                          text=True, timeout=5, check=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                            "--untracked-files=no"], capture_output=True, text=True,
                           timeout=5, check=True).stdout.strip()
  except (OSError, subprocess.SubprocessError):
    return None
  return head + ("+dirty" if dirty else "")


def versions() -> dict[str, Any]:
  """Versions of Python and the numerical stack, the JAX devices and the source commit."""
  out: dict[str, Any] = {"python": platform.python_version(),
                         "platform": platform.platform()}
  for name in VERSION_PACKAGES:
    try:
      out[name] = metadata.version(name)
    except metadata.PackageNotFoundError:
      out[name] = None
  try:
    import jax
    devices = jax.devices()
    out["backend"] = jax.default_backend()
    out["device"] = devices[0].device_kind if devices else None
    out["devices"] = [str(d) for d in devices]
  except Exception as e:  # noqa: BLE001  (a broken backend must not hide the versions)
    out["device"] = f"unavailable: {e}"
  out["git_commit"] = _git_commit()
  return out


# ------------------------------------------------------------------------ run directory


def timestamp() -> str:
  """Local time as ``YYYYmmdd-HHMMSS`` (the default run directory name)."""
  return datetime.datetime.now().strftime("%Y%m%d-%H%M%S")


def is_complete(path: str | os.PathLike) -> bool:
  """Whether ``path`` holds a finished run (its ``COMPLETE`` marker exists)."""
  return (pathlib.Path(path) / COMPLETE).is_file()


def new_run_dir(parent: str | os.PathLike) -> pathlib.Path:
  """Create and return a fresh ``<parent>/<timestamp>`` (``-2``, ``-3`` … if taken)."""
  parent = pathlib.Path(parent)
  parent.mkdir(parents=True, exist_ok=True)
  stamp = timestamp()
  for k in range(1, 10_000):
    path = parent / (stamp if k == 1 else f"{stamp}-{k}")
    try:
      path.mkdir()
      return path
    except FileExistsError:
      continue
  raise RunDirError(f"run.root: cannot make a fresh run directory in {parent}")


def _is_partial_run(path: pathlib.Path) -> bool:
  """Whether a directory without ``COMPLETE`` holds (part of) a run of ours.

  True when it holds ``config.yaml`` or ``FAILED`` (the first and the failure files of a
  run), or only our temporary files (a run killed while writing its first file).
  """
  if (path / CONFIG).is_file() or (path / FAILED).is_file():
    return True
  entries = list(path.iterdir())
  return bool(entries) and all(e.name.startswith(".") and e.name.endswith(".tmp")
                               for e in entries)


def _empty(path: pathlib.Path) -> None:
  for entry in path.iterdir():
    if entry.is_dir() and not entry.is_symlink():
      shutil.rmtree(entry)
    else:
      entry.unlink()


def prepare_run_dir(run_dir: str | os.PathLike | None, *, root: str | os.PathLike,
                    experiment: str, resume: bool = False) -> pathlib.Path:
  """The directory a new run writes to, created if needed.

  Args:
    run_dir: a given directory, or ``None`` for a fresh ``<root>/<experiment>/<timestamp>``.
    root: parent of default run directories.
    experiment: experiment name (sub-directory of ``root``).
    resume: ``run.resume``: a partial run in ``run_dir`` (no ``COMPLETE``; with or
      without ``FAILED``) is emptied and run again, as nothing runs there any more. A
      completed run is still refused here: check :func:`completed_run` first.

  Returns:
    The run directory (exists, empty).

  Raises:
    RunDirError: if ``run_dir`` holds a completed run (never overwritten), holds an
      unfinished run that did not record a failure (it may still be running; with
      ``resume`` it is rerun instead), or is a non-empty directory that is not a run. A
      directory of a *failed* run (``FAILED`` marker, no ``COMPLETE``) is emptied and
      reused.
  """
  if run_dir is None:
    return new_run_dir(pathlib.Path(root).expanduser() / experiment)
  path = pathlib.Path(run_dir).expanduser()
  if path.exists() and not path.is_dir():
    raise RunDirError(f"run.dir: {path} exists and is not a directory")
  if is_complete(path):
    raise RunDirError(f"run.dir: {path} holds a completed run (its {COMPLETE} marker "
                      "exists) and is never overwritten; choose a fresh run.dir, leave "
                      f"run.dir unset for a new {root}/{experiment}/<timestamp>, or rerun "
                      "with run.resume=true to skip the completed run")
  if path.is_dir() and any(path.iterdir()):
    if not (path / FAILED).is_file() and not (resume and _is_partial_run(path)):
      if (path / CONFIG).exists():
        what = ("holds an unfinished run (still running, or killed; run.resume=true "
                "reruns it if nothing runs there any more)")
      else:
        what = "is not empty and is not an mjx_musc run directory"
      raise RunDirError(f"run.dir: {path} {what}; choose another run.dir or remove it")
    _empty(path)  # a failed (or, resuming, a partial) run of ours: start it afresh
  path.mkdir(parents=True, exist_ok=True)
  return path


def _run_section_dropped(config_yaml: str) -> dict[str, Any]:
  from omegaconf import OmegaConf

  data = OmegaConf.to_container(OmegaConf.create(config_yaml))
  if not isinstance(data, dict):
    raise ValueError("a run config is a mapping")
  data.pop("run", None)
  return data


def _flat(obj: Any, prefix: str = "") -> dict[str, Any]:
  if isinstance(obj, dict):
    out: dict[str, Any] = {}
    for k, v in obj.items():
      out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) and v else
                 {f"{prefix}{k}": v})
    return out
  return {prefix.rstrip("."): obj}


def completed_run(run_dir: str | os.PathLike | None, config: str, *, resume: bool,
                  verbose: bool = True) -> pathlib.Path | None:
  """The completed run a resumed run skips: call it before a run does any work.

  With ``resume`` (``run.resume=true``) and a ``run_dir`` that holds ``COMPLETE``, the run
  is done already: this prints ``skipped: <run_dir> is complete (run.resume=true)`` and
  returns ``run_dir``, and the caller returns it without recomputing. In every other case
  it returns ``None`` and the run goes ahead (:func:`prepare_run_dir` decides about the
  directory).

  The completed run must be the same run: its ``config.yaml`` must equal ``config`` (the
  ``config.yaml`` this run would write) in every section but ``run`` (where the run is
  written, whether it resumes, the JAX cache). Both are compared as parsed YAML, so a
  changed command line, a changed config file or a changed default all count, while the
  order or the spelling of the overrides does not.

  Args:
    run_dir: ``run.dir`` (``None``: a fresh directory, nothing to skip).
    config: the resolved config YAML this run would write (:func:`mjx_musc.schema.to_yaml`).
    resume: ``run.resume``.
    verbose: print the ``skipped: ...`` line.

  Returns:
    ``run_dir`` as a path when the run is skipped, else ``None``.

  Raises:
    RunDirError: if the completed run in ``run_dir`` is a different run (naming the keys
      that differ) or has no readable ``config.yaml``.
  """
  if not resume or run_dir is None or not is_complete(pathlib.Path(run_dir).expanduser()):
    return None
  path = pathlib.Path(run_dir).expanduser()
  hint = ("; choose a fresh run.dir (for a sweep a fresh hydra.sweep.dir), or rerun the "
          "command that made it")
  try:
    theirs = _run_section_dropped((path / CONFIG).read_text(encoding="utf-8"))
  except Exception as e:  # noqa: BLE001  (missing, unreadable or not YAML)
    raise RunDirError(f"run.dir: {path} holds a completed run whose {CONFIG} cannot be "
                      f"read ({type(e).__name__}), so run.resume=true cannot tell whether it "
                      f"is this run{hint}") from None
  ours = _run_section_dropped(config)
  if theirs != ours:
    a, b = _flat(theirs), _flat(ours)
    get = lambda d, k: d.get(k, "<absent>")
    keys = sorted(k for k in a.keys() | b.keys() if get(a, k) != get(b, k))
    shown = ", ".join(f"{k}: {get(a, k)!r} there, {get(b, k)!r} here" for k in keys[:5])
    if len(keys) > 5:
      shown += f", ... ({len(keys)} keys)"
    raise RunDirError(f"run.dir: {path} holds a different completed run (run.resume=true "
                      f"skips only the same run; its {CONFIG} differs in {shown}){hint}")
  if verbose:
    print(f"skipped: {path} is complete (run.resume=true)", flush=True)
  return path


class RunDir:
  """An open run directory; use as a context manager around the run.

  On a normal exit it writes ``COMPLETE`` (last); on an exception (or Ctrl-C) it writes
  ``FAILED`` with the error and re-raises, so a failed run never looks complete::

    with RunDir.create(None, root="runs", experiment="demo") as run:
      run.write_text("config.yaml", text)
      run.save_npz("recording.npz", arrays)
  """

  def __init__(self, path: str | os.PathLike):
    self.path = pathlib.Path(path)
    self._done = False

  @classmethod
  def create(cls, run_dir: str | os.PathLike | None, *, root: str | os.PathLike,
             experiment: str, resume: bool = False) -> RunDir:
    """Open a new run directory (see :func:`prepare_run_dir`)."""
    return cls(prepare_run_dir(run_dir, root=root, experiment=experiment, resume=resume))

  def __enter__(self) -> RunDir:
    return self

  def __exit__(self, exc_type, exc, tb) -> bool:
    if exc is None:
      self.complete()
    else:
      self.fail(exc)
      if hasattr(exc, "add_note"):
        exc.add_note(f"run directory: {self.path} (marked FAILED; files kept for inspection)")
    return False

  def file(self, name: str) -> pathlib.Path:
    """Path of a file of this run."""
    return self.path / name

  def _check_open(self) -> None:
    if self._done or is_complete(self.path):
      raise RunDirError(f"{self.path}: the run is finished; its files are not rewritten")

  def write_text(self, name: str, text: str) -> pathlib.Path:
    self._check_open()
    return atomic_write_text(self.file(name), text)

  def write_bytes(self, name: str, data: bytes) -> pathlib.Path:
    self._check_open()
    return atomic_write_bytes(self.file(name), data)

  def write_json(self, name: str, obj: Any) -> pathlib.Path:
    self._check_open()
    return write_json(self.file(name), obj)

  def write_csv(self, name: str, rows: Sequence[Mapping[str, Any]]) -> pathlib.Path:
    self._check_open()
    return write_csv(self.file(name), rows)

  def save_npz(self, name: str, arrays: Mapping[str, Any]) -> pathlib.Path:
    self._check_open()
    return save_npz(self.file(name), arrays)

  def write_metadata(self, config_yaml: str, seed: int,
                     overrides: Sequence[str] | None = None) -> None:
    """Write ``config.yaml``, ``versions.json``, ``seed`` (and ``overrides.yaml``)."""
    self.write_text(CONFIG, config_yaml)
    self.write_json("versions.json", versions())
    self.write_text("seed", f"{int(seed)}\n")
    if overrides:
      from omegaconf import OmegaConf
      self.write_text("overrides.yaml", OmegaConf.to_yaml(OmegaConf.create(list(overrides))))

  def complete(self) -> None:
    """Write the ``COMPLETE`` marker (the last file of a run)."""
    self._check_open()
    with contextlib.suppress(FileNotFoundError):
      (self.path / FAILED).unlink()
    atomic_write_text(self.file(COMPLETE), datetime.datetime.now().isoformat() + "\n")
    self._done = True

  def fail(self, exc: BaseException) -> None:
    """Write the ``FAILED`` marker with the error (never ``COMPLETE``)."""
    if self._done:
      return
    text = "".join(traceback.format_exception_only(type(exc), exc))
    if isinstance(exc, KeyboardInterrupt):
      text = "interrupted (KeyboardInterrupt)\n"
    try:
      atomic_write_text(self.file(FAILED), text)
    except OSError as e:  # the original error matters more
      print(f"warning: could not write {self.file(FAILED)}: {e}", file=sys.stderr)
    self._done = True


def iter_runs(root: str | os.PathLike, experiment: str | None = None,
              complete_only: bool = True) -> Iterator[pathlib.Path]:
  """Run directories under ``root`` (optionally of one experiment), oldest first."""
  base = pathlib.Path(root) / experiment if experiment else pathlib.Path(root)
  pattern = "*" if experiment else "*/*"
  for path in sorted(base.glob(pattern)):
    if path.is_dir() and (is_complete(path) or not complete_only):
      yield path


class SweepJob(NamedTuple):
  """One job directory of a sweep (:func:`sweep_jobs`)."""

  path: pathlib.Path  # the job's run directory, <hydra.sweep.dir>/<hydra.sweep.subdir>
  overrides: list[str]  # its overrides.yaml: the job's command-line overrides
  complete: bool  # holds COMPLETE
  failed: bool  # holds FAILED (neither: unfinished, still running or killed)


def sweep_jobs(sweep_dir: str | os.PathLike) -> list[SweepJob]:
  """The job directories of an ``mjx-musc -m`` sweep, by job number.

  Every sub-directory of ``sweep_dir`` that holds a run (``config.yaml``, ``COMPLETE`` or
  ``FAILED``) counts; hidden ones (submitit's ``.submitit``) and ``multirun.yaml`` do not.
  """
  from omegaconf import OmegaConf

  out = []
  for path in pathlib.Path(sweep_dir).iterdir():
    if path.name.startswith(".") or not path.is_dir():
      continue
    if not any((path / n).is_file() for n in (CONFIG, COMPLETE, FAILED)):
      continue
    overrides: list[str] = []
    if (path / "overrides.yaml").is_file():
      overrides = [str(o) for o in OmegaConf.load(path / "overrides.yaml")]
    out.append(SweepJob(path, overrides, is_complete(path), (path / FAILED).is_file()))
  key = lambda j: (0, int(j.path.name), "") if j.path.name.isdigit() else (1, 0, j.path.name)
  return sorted(out, key=key)


