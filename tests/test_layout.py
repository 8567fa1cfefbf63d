"""Import-layer contract of DESIGN.md "Layering", checked by parsing every module with ast,
plus packaging facts (console script, package data, the CI/README test command)."""

import ast
import re
try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ["polyhedra", "mutual_potential", "fidelity", "comparisons"]  # a package imports only to its left
KERNEL_ALLOWED = {"numpy", "numba", "math"}
# DESIGN.md "Physics kernels": dop853.py takes its tableau from SciPy at import time.
KERNEL_EXCEPTIONS = {"dop853.py": {"scipy.integrate._ivp.dop853_coefficients", "scipy.integrate._ivp",
                                   "scipy.integrate", "scipy"}}
RESTRICTED = {  # top-level module -> files (relative to ROOT) allowed to import it
    "mcap": ("fidelity/record/",),
    "rerun": ("fidelity/record/",),
    "foxglove": ("fidelity/record/",),
    "mcap_protobuf": ("fidelity/record/",),
    "matplotlib": ("comparisons/",),
    "dask": ("comparisons/sweep.py",),
    "distributed": ("comparisons/sweep.py",),
}


def modules():
    for pkg in LAYERS:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield pkg, path


def imported_names(path: Path):
    """Absolute dotted names imported anywhere in the file (relative imports resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    pkg_parts = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[: len(pkg_parts) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:
                    names += [f"{mod}.{a.name}" for a in node.names]
                else:
                    names.append(mod)
            else:
                names.append(node.module)
    return names


ALL = list(modules())


def test_there_are_modules_to_check():
    assert any(p.name == "cli.py" for _, p in ALL)
    assert any("kernels" in p.parts for _, p in ALL)


@pytest.mark.parametrize("pkg,path", ALL, ids=[str(p.relative_to(ROOT)) for _, p in ALL])
def test_layering(pkg, path):
    rank = LAYERS.index(pkg)
    for name in imported_names(path):
        top = name.split(".")[0]
        if top in LAYERS:
            assert LAYERS.index(top) <= rank, f"{path.relative_to(ROOT)} imports {name} (layer violation)"


KERNELS = sorted((ROOT / "mutual_potential" / "kernels").glob("*.py"))


@pytest.mark.parametrize("path", KERNELS, ids=[p.name for p in KERNELS])
def test_kernels_import_only_numpy_numba_math(path):
    allowed_extra = KERNEL_EXCEPTIONS.get(path.name, set())
    for name in imported_names(path):
        top = name.split(".")[0]
        ok = (top in KERNEL_ALLOWED or name.startswith("mutual_potential.kernels") or name in allowed_extra)
        assert ok, f"kernel {path.name} imports {name}"


@pytest.mark.parametrize("path", KERNELS, ids=[p.name for p in KERNELS])
def test_kernels_never_fastmath(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "fastmath":
            assert isinstance(node.value, ast.Constant) and node.value.value is False, f"fastmath in {path.name}"


@pytest.mark.parametrize("pkg,path", ALL, ids=[str(p.relative_to(ROOT)) for _, p in ALL])
def test_restricted_imports(pkg, path):
    rel = str(path.relative_to(ROOT))
    for name in imported_names(path):
        top = name.split(".")[0]
        if top in RESTRICTED:
            assert any(rel == a or (a.endswith("/") and rel.startswith(a)) for a in RESTRICTED[top]), \
                f"{rel} imports {name}; only {RESTRICTED[top]} may"


def test_fidelity_cli_does_not_import_comparisons():
    names = imported_names(ROOT / "fidelity" / "cli.py")
    assert not any(n.split(".")[0] == "comparisons" for n in names)


# ------------------------------------------------------------------ packaging


def pyproject():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_console_script_and_entry_point_group():
    pp = pyproject()
    assert pp["project"]["scripts"]["fidelity"] == "fidelity.cli:main"
    assert "fidelity.commands" in pp["project"]["entry-points"]
    data = pp["tool"]["setuptools"]["package-data"]
    assert "*.toml" in data["fidelity.scenarios"] and "thresholds.toml" in data["fidelity"]
    assert (ROOT / "fidelity" / "scenarios" / "didymos-stable.toml").is_file()


def test_installed_distribution_ships_scenarios():
    from importlib import metadata

    try:
        dist = metadata.distribution("binary-dissipation-harness")
    except metadata.PackageNotFoundError:
        pytest.skip("package not installed (running from the source tree only)")
    files = {str(f) for f in (dist.files or [])}
    if not any(f.endswith(".py") and f.startswith("fidelity/") for f in files):
        pytest.skip("editable install: no file list to check")
    for name in ("didymos-stable", "didymos-unstable"):
        assert f"fidelity/scenarios/{name}.toml" in files


def readme_test_command() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- test-command -->\s*```(?:bash|sh)?\n(.+?)\n```", text, re.S)
    assert m, "README.md lacks the marked test-command block"
    return m.group(1).strip()


def test_ci_runs_exactly_the_readme_test_command():
    cmd = readme_test_command()
    assert "pytest" in cmd and '-m "not slow"' in cmd
    ci = (ROOT / ".ci" / "run").read_text()
    assert ci.startswith("#!/usr/bin/env bash") and "set -euo pipefail" in ci
    # .ci/run extracts the command from README.md (same marker), so they cannot drift apart
    assert "<!-- test-command -->" in ci and "README.md" in ci
    assert "NUMBA_CACHE_DIR" in ci and "-m venv" in ci and "5" in ci


def test_ci_extraction_matches_readme():
    """Run the same awk extraction as .ci/run and compare with the README block."""
    import shutil
    import subprocess

    if shutil.which("awk") is None:
        pytest.skip("awk not available")
    ci = (ROOT / ".ci" / "run").read_text()
    prog = re.search(r"awk '(.+?)' README.md", ci).group(1)
    out = subprocess.run(["awk", prog, "README.md"], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == readme_test_command()


def test_readme_documents_every_column_and_field():
    import dataclasses

    from fidelity.config import SECTIONS
    from fidelity.output import COLUMNS

    text = (ROOT / "README.md").read_text()
    missing = [c for c in COLUMNS if f"| `{c}` |" not in text]
    assert not missing, f"columns not documented in README.md: {missing}"
    undocumented = []
    for sec, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            if f"`{sec}.{f.name}`" not in text:
                undocumented.append(f"{sec}.{f.name}")
    assert not undocumented, f"scenario fields not documented in README.md: {undocumented}"


def test_no_absolute_machine_paths_in_sources():
    pat = re.compile(r"/work/|/home/\w+|/Users/\w+")
    offenders = []
    for pkg, path in ALL:
        if pat.search(path.read_text()):
            offenders.append(str(path.relative_to(ROOT)))
    for path in (ROOT / "fidelity" / "scenarios").glob("*.toml"):
        if pat.search(path.read_text()):
            offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, offenders
