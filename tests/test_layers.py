"""The layer rule, read from the source: report imports nothing from perception, gripper or the CLI, store
nothing from analysis, the pure layers import no I/O layer, and the output path checks that the CLI and the
report share (suregrip/output_paths.py) sit below both."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

PKG = REPO / "suregrip"


def _imports(folder: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for py in sorted(folder.rglob("*.py")):
        names: set[str] = set()
        for node in ast.walk(ast.parse(py.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
        out[str(py.relative_to(REPO))] = names
    return out


def _offenders(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    return [f"{f}: {m}" for f, mods in _imports(PKG / folder).items() for m in sorted(mods)
            if any(m == p or m.startswith(p + ".") for p in forbidden)]


def test_report_reads_run_folders_only():
    assert _offenders("report", ("suregrip.perception", "suregrip.gripper", "suregrip.devices", "suregrip.runner",
                                 "suregrip.sim", "suregrip.cli")) == []


def test_store_imports_nothing_above_it():
    assert _offenders("store", ("suregrip.analysis", "suregrip.report", "suregrip.runner", "suregrip.cli")) == []


def test_analysis_imports_no_io_or_presentation():
    assert _offenders("analysis", ("suregrip.report", "suregrip.runner", "suregrip.devices", "suregrip.cli")) == []


def test_output_paths_sit_below_cli_and_report():
    imports = _imports(PKG)["suregrip/output_paths.py"]
    assert sorted(m for m in imports if m.startswith("suregrip")) == ["suregrip.errors"]
