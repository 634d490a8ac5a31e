"""The package's import graph has no cycle, function-local imports included.

A cycle that a local import hides still couples the modules it joins (each needs the
other to be importable) and breaks the one-way layering of docs/design.md §6. The graph
is read from the source with ``ast``: no module is imported.
"""

from __future__ import annotations

import ast
import pathlib

import mjx_musc

PACKAGE = pathlib.Path(mjx_musc.__file__).parent


def _imports(path: pathlib.Path, modules: set[str]) -> set[str]:
  """The package modules that ``path`` imports anywhere in its body."""
  out: set[str] = set()
  for node in ast.walk(ast.parse(path.read_text(), str(path))):
    if isinstance(node, ast.Import):
      names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
      # ``from mjx_musc import x`` imports the module mjx_musc.x when there is one
      names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    else:
      continue
    out |= {n for n in names if n in modules}
  return out


def import_graph() -> dict[str, set[str]]:
  """``{module: modules of mjx_musc it imports}`` over every module of the package."""
  files = {f"mjx_musc.{p.relative_to(PACKAGE).with_suffix('').as_posix().replace('/', '.')}": p
           for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"}
  modules = set(files) | {"mjx_musc"}
  return {name: _imports(path, modules) - {name, "mjx_musc"} for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
  """One cycle ``[a, b, …, a]`` of ``graph``, or ``None`` (depth-first search)."""
  state: dict[str, int] = {}  # 1: on the current path, 2: done
  path: list[str] = []

  def visit(node: str) -> list[str] | None:
    state[node] = 1
    path.append(node)
    for nxt in sorted(graph.get(node, ())):
      if state.get(nxt) == 1:
        return path[path.index(nxt):] + [nxt]
      if nxt not in state and (found := visit(nxt)):
        return found
    path.pop()
    state[node] = 2
    return None

  for node in sorted(graph):
    if node not in state and (found := visit(node)):
      return found
  return None


def test_cycle_finder_finds_a_hidden_cycle():
  assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
  assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_package_has_no_import_cycle():
  graph = import_graph()
  assert {"mjx_musc.sim.body", "mjx_musc.runners.registry", "mjx_musc.protocol.tasks"} <= set(graph)
  assert "mjx_musc.runners.registry" in graph["mjx_musc.cli"]  # local imports are read too
  cycle = find_cycle(graph)
  assert cycle is None, " -> ".join(cycle)


#: The layers, lowest first (docs/design.md §6.1): the package root holds the base modules
#: (errors, schema, frames, batching, runs) and the entry point ``cli``.
LAYERS = ("base", "sim", "model", "protocol", "report", "runners", "cli")


def layer_of(module: str) -> str:
  """The layer of a package module, read from its folder."""
  parts = module.split(".")
  if len(parts) == 2:
    return "cli" if parts[1] == "cli" else "base"
  return parts[1]


def test_every_module_is_in_a_layer():
  assert {layer_of(m) for m in import_graph()} <= set(LAYERS)


def test_imports_go_one_way():
  """A module imports only from its own layer or lower ones (local imports included)."""
  rank = {name: i for i, name in enumerate(LAYERS)}
  upward = [f"{m} -> {d}" for m, deps in sorted(import_graph().items()) for d in sorted(deps)
            if rank[layer_of(d)] > rank[layer_of(m)]]
  assert not upward, "\n".join(upward)


MAX_MODULE_LINES = 800


def test_no_module_over_800_lines():
  """A module past 800 lines mixes concerns (issue 18); split it along one."""
  long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
          if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
  assert not long, long
