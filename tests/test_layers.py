"""The package's layers: no module imports from a row above its own (docs/design.md).

The layer table is the ``text`` block under "## Layers" in docs/design.md: one row per line,
top row first, the row's packages (``name/``) and top-level modules (``name``) separated by
commas before two or more spaces and a description. A module may import from its own row and
any row below it, never from one above; imports inside functions count (a lazy import is still
a dependency), and so do type-only ones. Every package and top-level module of src/forcetrace
must be in the table; a new module in a package the table names needs no change here.
"""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "forcetrace"
DESIGN = ROOT / "docs" / "design.md"
MAX_TOP_MODULES = 8


def layer_rows(markdown: str) -> dict[str, int]:
    """Each unit (a package or a top-level module, without its ``/``) -> its row, 0 at the top.

    Raises:
        ValueError: no layer table, or a unit named in two rows.
    """
    section = markdown.split("\n## Layers", 1)
    if len(section) < 2 or "```text" not in section[1]:
        raise ValueError("docs/design.md has no ```text layer table under '## Layers'")
    block = section[1].split("```text", 1)[1].split("```", 1)[0]
    rows: dict[str, int] = {}
    for index, line in enumerate(l for l in block.splitlines() if l.strip()):
        names = re.split(r"\s{2,}", line.strip(), maxsplit=1)[0]
        for name in (n.strip().rstrip("/") for n in names.split(",")):
            if name in rows:
                raise ValueError(f"{name} is in two rows of the layer table")
            rows[name] = index
    return rows


def unit_of(module: str) -> str:
    """``forcetrace.tracing.loop`` -> ``tracing``; ``forcetrace`` -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def module_name(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(["forcetrace", *parts])


def imported_modules(path: Path, package: Path) -> list[tuple[int, str]]:
    """(line, module) of every forcetrace module a file imports, anywhere in it."""
    own = module_name(path, package)
    is_package = path.name == "__init__.py"
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "forcetrace"]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = own.split(".") if is_package else own.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, module] if module else base)
            if module.split(".")[0] != "forcetrace":
                continue
            if module == "forcetrace":
                found += [(node.lineno, f"forcetrace.{a.name}" if _is_module(package, a.name)
                           else "forcetrace") for a in node.names]
            else:
                found.append((node.lineno, module))
    return found


def _is_module(package: Path, name: str) -> bool:
    return (package / f"{name}.py").is_file() or (package / name / "__init__.py").is_file()


def upward_imports(rows: dict[str, int], package: Path) -> list[str]:
    """Every import from a row above the importing module's, as 'file:line (unit) imports ...'."""
    upward = []
    for path in sorted(package.rglob("*.py")):
        source = unit_of(module_name(path, package))
        for line, module in imported_modules(path, package):
            target = unit_of(module)
            if source in rows and target in rows and rows[target] < rows[source]:
                upward.append(f"{path.relative_to(package.parent)}:{line} ({source}, row "
                              f"{rows[source]}) imports {module} ({target}, row {rows[target]})")
    return upward


def units_of(package: Path) -> set[str]:
    """The package's top-level modules (``__init__`` aside) and packages."""
    units = {p.stem for p in package.glob("*.py") if p.name != "__init__.py"}
    return units | {p.name for p in package.iterdir() if (p / "__init__.py").is_file()}


def test_every_package_and_top_level_module_has_a_row() -> None:
    rows = layer_rows(DESIGN.read_text(encoding="utf-8"))
    missing = sorted(units_of(PACKAGE) - set(rows))
    assert not missing, (f"not in the layer table of docs/design.md: {', '.join(missing)}; "
                         "add each to the row it belongs to")


def test_no_module_imports_from_a_layer_above_its_own() -> None:
    upward = upward_imports(layer_rows(DESIGN.read_text(encoding="utf-8")), PACKAGE)
    assert not upward, "imports that run up the layers:\n" + "\n".join(upward)


def test_at_most_eight_modules_at_the_top_and_no_two_modules_of_one_name() -> None:
    top = sorted(p.name for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    assert len(top) <= MAX_TOP_MODULES, f"{len(top)} modules at the top of the package: {top}"
    names = Counter(p.name for p in PACKAGE.rglob("*.py") if p.name != "__init__.py")
    twice = sorted(name for name, count in names.items() if count > 1)
    assert not twice, f"module names used twice: {twice}"


def test_the_layer_table_reads_as_documented() -> None:
    markdown = ("# D\n\n## Layers\n\n```text\ncli                 top\n"
                "commands/, shell/   what a person types\nerrors              bottom\n```\n")
    assert layer_rows(markdown) == {"cli": 0, "commands": 1, "shell": 1, "errors": 2}


def test_an_upward_import_is_found_even_inside_a_function(tmp_path: Path) -> None:
    package = tmp_path / "forcetrace"
    (package / "commands").mkdir(parents=True)
    (package / "__init__.py").write_text("from forcetrace.errors import Base\n")
    (package / "commands" / "__init__.py").write_text("")
    (package / "commands" / "common.py").write_text("from forcetrace import errors\nfrom . import x\n")
    (package / "errors.py").write_text("def later():\n    from forcetrace.commands import common\n")
    rows = {"commands": 0, "errors": 1, "__init__": 1}
    assert upward_imports(rows, package) == [
        "forcetrace/errors.py:2 (errors, row 1) imports forcetrace.commands (commands, row 0)"]
    assert units_of(package) == {"commands", "errors"}
