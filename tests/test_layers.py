"""The layers of docs/architecture.md hold: imports point down, no cycles, core stays pure.

The import graph is read from the source of every module (every ``import`` statement, those
inside functions included), so a lazy import of a higher layer fails here as much as a top one.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import orbitscan

PACKAGE_DIR = Path(orbitscan.__file__).parent

# Lowest first. A module may import its own layer and any layer below it, never one above.
LAYERS = ("data", "core", "io", "sim", "vehicles", "sitl", "app", "dashboard", "cli")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The orbitscan modules that ``name`` imports (a ``from a import b`` of a module b is a.b)."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join([*base, *([node.module] if node.module else [])])
            else:
                source = node.module or ""
            subs = {f"{source}.{a.name}" for a in node.names}
            hit = subs & known
            out.update(hit)
            if len(hit) < len(subs):
                out.add(source)
    return {m for m in out if m.startswith("orbitscan.") and m in known and m != name}


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {n: _imports(n, p, known) for n, p in mods.items()}


def _layer(name: str) -> int | None:
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_package_has_a_layer():
    top = {n.split(".")[1] for n in _modules() if n.count(".") >= 1}
    top -= {"__main__"}
    assert top <= set(LAYERS), f"packages with no layer in LAYERS: {sorted(top - set(LAYERS))}"


def test_imports_point_down():
    upward = [
        f"{a} -> {b}"
        for a, bs in _graph().items()
        for b in bs
        if (la := _layer(a)) is not None and (lb := _layer(b)) is not None and lb > la
    ]
    assert not upward, "imports of a higher layer:\n" + "\n".join(sorted(upward))


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_finder_finds_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


# --- core/ is pure ---------------------------------------------------------------------------
_IMPURE_MODULES = {"asyncio", "time", "datetime", "socket", "subprocess", "threading", "tempfile"}
_IMPURE_CALLS = {
    "open",
    "read_text",
    "write_text",
    "read_bytes",
    "write_bytes",
    "mkdir",
    "unlink",
    "imread",
    "imwrite",
    "savez",
    "print",
}


def _impurities(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [(node.module or "").split(".")[0]]
        found += [f"line {node.lineno}: imports {n}" for n in names if n in _IMPURE_MODULES]
        if isinstance(node, ast.Call):
            f = node.func
            called = (
                f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            )
            if called in _IMPURE_CALLS:
                found.append(f"line {node.lineno}: calls {called}()")
    return found


def test_core_opens_no_file_reads_no_clock_and_imports_no_asyncio():
    bad = [
        f"{name} {what}"
        for name, path in _modules().items()
        if name.startswith("orbitscan.core")
        for what in _impurities(path)
    ]
    assert not bad, "core/ must stay pure:\n" + "\n".join(bad)


def test_the_purity_check_sees_a_file_open(tmp_path: Path):
    p = tmp_path / "m.py"
    p.write_text("import time\n\ndef f(x):\n    return open(x).read(), time.time()\n")
    assert _impurities(p) == ["line 1: imports time", "line 4: calls open()"]


def test_core_imports_nothing_heavy():
    code = (
        "import sys, pkgutil, importlib, orbitscan.core as c\n"
        "for m in pkgutil.walk_packages(c.__path__, 'orbitscan.core.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = [n for n in ('mujoco', 'mavsdk', 'pymavlink', 'fastapi', 'uvicorn', 'asyncio', 'pycolmap')"
        " if n in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core imported: {out.stdout.strip()}"


# --- one job per file ------------------------------------------------------------------------
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 100  # longer only with a "# long: <reason>" comment at the def


def _long_functions(path: Path) -> list[str]:
    src = path.read_text(encoding="utf-8")
    lines = src.split("\n")
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            n = (node.end_lineno or node.lineno) - node.lineno + 1
            first = node.decorator_list[0].lineno if node.decorator_list else node.lineno
            around = "\n".join(lines[max(0, first - 3) : node.lineno + 1])
            if n > MAX_FUNCTION_LINES and "# long:" not in around:
                out.append(f"{node.name} ({n} lines)")
    return out


def test_no_file_over_600_lines():
    big = [
        f"{name}: {n} lines"
        for name, path in _modules().items()
        if (n := path.read_text(encoding="utf-8").count("\n") + 1) > MAX_FILE_LINES
    ]
    assert not big, "files doing more than one job:\n" + "\n".join(big)


def test_no_function_over_100_lines_without_a_reason():
    long = [f"{name}.{f}" for name, path in _modules().items() for f in _long_functions(path)]
    assert not long, "functions over 100 lines with no '# long:' reason:\n" + "\n".join(long)


def test_the_length_check_sees_a_long_function(tmp_path: Path):
    body = "\n".join(f"    x{i} = {i}" for i in range(110))
    p = tmp_path / "m.py"
    p.write_text(f"def f():\n{body}\n\n\n# long: one table\ndef g():\n{body}\n")
    assert _long_functions(p) == ["f (111 lines)"]
