"""Imports run one way, from the environment up to the CLI, with no cycle (the layer order
is written in onis/constants.py), and parsing the DAG imports neither MuJoCo nor torch."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

PKG = ROOT / "onis"
# lower number = lower layer; a module may import its own layer or a lower one (onis/constants.py)
LAYERS = {"constants": 0, "utils": 0, "tracking": 0, "spec": 1, "params": 1, "config": 1, "stage_io": 1, "nn": 2, "train": 2, "envs": 3,
          "data": 4, "clip": 5,
          "skills": 6, "dynamics": 7, "evaluate": 8, "baselines": 9, "report": 10, "pipeline": 11,
          "variants": 11, "cli": 12,
          "__main__": 12}


def modules(pkg: Path = PKG) -> dict[str, Path]:
    out = {}
    for p in pkg.rglob("*.py"):
        name = ".".join(("onis",) + p.relative_to(pkg).with_suffix("").parts)
        out[name[: -len(".__init__")] if name.endswith(".__init__") else name] = p
    return out


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Every import of every module (function-level ones too), as the onis modules it names;
    ``from pkg import sub`` names ``pkg.sub`` (not ``pkg``) when ``sub`` is a module."""
    edges: dict[str, set[str]] = {}
    for m, p in mods.items():
        pkg_parts = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        out = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name in mods}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(pkg_parts[: len(pkg_parts) - node.level + 1] + ([node.module] if node.module else []))
                subs = {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods}
                rest = [a for a in node.names if f"{base}.{a.name}" not in mods]
                out |= subs
                if rest and base in mods:
                    out.add(base)
        edges[m] = out - {m}
    return edges


def layer(m: str) -> int:
    parts = m.split(".")
    return LAYERS[parts[1] if len(parts) > 1 else "constants"]


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def violations(edges) -> list[str]:
    return sorted(f"{m} (layer {layer(m)}) imports {t} (layer {layer(t)})"
                  for m, ts in edges.items() for t in ts if layer(t) > layer(m))


def test_every_module_has_a_layer():
    assert {m.split(".")[1] for m in modules() if "." in m} <= set(LAYERS)


def test_imports_run_one_way_without_cycles():
    edges = imports(modules())
    assert violations(edges) == []
    # package __init__ files that re-export their submodules are no cycle: only the submodules count
    assert [c for c in cycles(edges)] == []


def test_dynamics_and_baselines_train_without_the_skills_package():
    """The training loop is onis.train: neither Algorithm 1 nor a baseline reaches into
    onis.skills (they read skill labels from files, not from the skills' code)."""
    edges = imports(modules())
    assert sorted((m, t) for m, ts in edges.items() for t in ts
                  if m.startswith(("onis.dynamics", "onis.baselines")) and t.startswith("onis.skills")) == []
    trainers = {m for m, ts in edges.items() if "onis.train" in ts or "onis.train.loop" in ts}
    assert {"onis.dynamics.train", "onis.baselines.family", "onis.skills.s_onis", "onis.skills.u_onis",
            "onis.skills.decoder"} <= trainers


def test_the_check_bites(tmp_path):
    """A wrong-way import and a cycle, planted in a copy of two modules, are found."""
    edges = imports(modules())
    edges["onis.envs.scene"] = edges["onis.envs.scene"] | {"onis.skills.windows"}
    edges["onis.envs.object_spec"] = edges["onis.envs.object_spec"] | {"onis.envs.objects"}
    assert any("onis.envs.scene (layer 3) imports onis.skills.windows" in v for v in violations(edges))
    assert any("onis.envs.objects" in c and "onis.envs.object_spec" in c for c in cycles(edges))


def test_parsing_the_dag_imports_no_mujoco_or_torch():
    code = ("import sys; from onis.pipeline import Pipeline; "
            "p = Pipeline.from_params('params.yaml', profile='quick'); p.jobs(); "
            "print(sorted(m for m in ('torch', 'mujoco', 'numpy', 'h5py', 'onis.envs') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
