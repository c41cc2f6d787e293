"""The architecture holds (docs/architecture.md): the import contract of pyproject.toml
(layers, no cycles; import-linter sees imports inside functions too) passes, and fails
on a violation planted in a copy of the package; no model-kind test outside the kind
modules; the engine description loads without the numerical stack."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "mountopt"
LINT = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")


def _lint(cwd: Path, env_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([LINT], cwd=cwd, capture_output=True, text=True,
                          env={"PYTHONPATH": str(env_path), "PATH": "/usr/bin:/bin"})


def test_the_import_contract_holds():
    res = _lint(ROOT, ROOT / "src")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 kept, 0 broken" in res.stdout, res.stdout


@pytest.mark.parametrize("module, line, broken", [
    # the library importing the command line (a lazy import, as the old one was)
    ("design/mount_design.py", "def _planted():\n    from mountopt.cli.common import build_spec\n",
     "mountopt.design is not allowed to import mountopt.cli"),
    # the description importing the model
    ("description/engine.py", "import mountopt.model.system\n",
     "mountopt.description is not allowed to import mountopt.model"),
    # a cycle inside the model package
    ("model/params.py", "def _planted():\n    import mountopt.model.system\n",
     "No cycles are allowed in mountopt.model"),
])
def test_a_planted_violation_breaks_the_contract(tmp_path, module, line, broken):
    """The contract can fail: a copy of the package with one planted import."""
    shutil.copytree(SRC, tmp_path / "src" / "mountopt",
                    ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.c"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "src" / "mountopt" / module
    target.write_text(target.read_text() + "\n\n" + line)
    res = _lint(tmp_path, tmp_path / "src")
    assert res.returncode != 0, res.stdout
    assert broken in res.stdout, res.stdout


def test_no_model_kind_test_outside_the_kinds():
    """Callers ask the kind (``engine.parts``), never test ``model.dof`` or a kind's
    name: the only reads of ``dof`` are in the description (which selects the body
    kind) and the kind modules."""
    allowed = {SRC / "description" / "kinds.py", SRC / "description" / "engine.py",
               SRC / "description" / "core.py"}
    kind_dir = SRC / "model" / "kinds"
    # a read of dof or a test of a kind's name, in code (strings blanked out) ...
    in_code = re.compile(r"\.dof\b|\.(body|source|receiver)\.name\s*[=!]=")
    # ... or a comparison with a body kind's name
    compared = re.compile(r"[=!]=\s*[\"'](spatial|planar)[\"']")
    found = []
    for path in SRC.rglob("*.py"):
        if path in allowed or kind_dir in path.parents:
            continue
        for n, text in enumerate(path.read_text().splitlines(), 1):
            raw = text.split("#", 1)[0]
            code = re.sub(r'"[^"]*"|\'[^\']*\'', '""', raw)
            if in_code.search(code) or compared.search(raw):
                found.append(f"{path.relative_to(ROOT)}:{n}: {text.strip()}")
    assert not found, "\n".join(found)


def test_the_description_loads_without_the_numerical_stack():
    """``import mountopt.description.engine`` (the engine description) loads neither
    CasADi nor pandas: a tool that only reads or checks engine files stays light."""
    code = ("import sys, mountopt.description.engine; "
            "print(sorted(m for m in ('casadi', 'pandas') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "[]", res.stdout
