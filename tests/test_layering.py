"""The pure packages import no shell package, at module level or inside functions."""

import ast
from pathlib import Path

import poem

PURE = ("genotype", "learner", "pbt", "sim")
SHELL = ("store", "runtime", "analysis", "viz", "cli", "experiment", "train")


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return names


def test_pure_packages_import_no_shell_package():
    root = Path(poem.__file__).parent
    found = []
    for pkg in PURE:
        files = sorted((root / pkg).rglob("*.py"))
        assert files, pkg
        for f in files:
            for name in _imports(f):
                parts = name.split(".")
                if parts[0] == "poem" and len(parts) > 1 and parts[1] in SHELL:
                    found.append(f"{f.relative_to(root)}: {name}")
    assert found == []


def test_the_scan_sees_function_level_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def g():\n    from poem.store.league import LeagueLog\n")
    assert "poem.store.league" in _imports(f)
