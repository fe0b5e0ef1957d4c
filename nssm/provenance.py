"""Code fingerprints: which library files a stage depends on, and a hash of them.

Snakemake reruns a job when its shell command or params change, but it does not see the Python
modules a stage script imports. Each rule therefore passes ``code_fingerprint(stage script)`` as
a param: a hash of the script and of every ``nssm`` module it imports, transitively (found by
reading the import statements, including lazy imports inside functions). Editing a module reruns
exactly the stages that import it. The stage stores the same fingerprint in its artifact.

A stage depends on its own artifact layout only: each layout sits in its stage's module
(``nssm/stages/<stage>.py``), and the layouts of the artifacts a stage reads are looked up at run
time (:func:`nssm.layout.layout_of`), not imported, so documenting one stage's fields reruns that
stage alone (a changed input layout reruns the producer, whose new artifact reruns the consumer).
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

PACKAGE = "nssm"
PACKAGE_DIR = Path(__file__).resolve().parent


def _module_file(module: str) -> Path | None:
    """``nssm.x.y`` -> the file defining it, or None when it is not part of this package."""
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path) -> str | None:
    try:
        rel = path.resolve().relative_to(PACKAGE_DIR)
    except ValueError:
        return None
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([PACKAGE] + parts)


def _imported_modules(path: Path) -> set[str]:
    """Absolute names of the nssm modules imported anywhere in ``path``."""
    stat = path.stat()
    return _parsed_imports(str(path), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=None)
def _parsed_imports(name: str, mtime_ns: int, size: int) -> frozenset[str]:
    # every stage imports much the same modules: each file is parsed once per (mtime, size), not once per
    # stage and call (the Snakefile fingerprints all 16 stages at every start: 3.1 s, now 0.5 s)
    path = Path(name)
    tree = ast.parse(path.read_text(), filename=name)
    own = _module_name(path)
    package = None
    if own is not None:
        package = own if path.name == "__init__.py" else own.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if package is None:
                    continue
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            found.add(stem)
            # "from nssm import meshio" imports a submodule
            found.update(f"{stem}.{alias.name}" for alias in node.names)
    return frozenset(m for m in found if m == PACKAGE or m.startswith(PACKAGE + "."))


def dependency_files(script) -> list[Path]:
    """The script plus every nssm module file it depends on, transitively, sorted."""
    script = Path(script).resolve()
    seen: set[Path] = set()
    todo = [script]
    # the package __init__ runs on any import of the package
    init = PACKAGE_DIR / "__init__.py"
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        modules = _imported_modules(path)
        if modules:
            todo.append(init)
        for module in modules:
            parts = module.split(".")
            # importing nssm.a.b also executes nssm/a/__init__.py
            for i in range(1, len(parts) + 1):
                file = _module_file(".".join(parts[:i]))
                if file is not None and file not in seen:
                    todo.append(file)
    return sorted(seen)


@lru_cache(maxsize=None)
def _cached_fingerprint(script: str, stamp: tuple) -> str:
    digest = hashlib.sha256()
    root = PACKAGE_DIR.parent
    for path in dependency_files(script):
        try:
            name = str(path.relative_to(root))
        except ValueError:
            name = path.name
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def code_fingerprint(script) -> str:
    """Short hash of the stage script and the nssm modules it imports (transitively)."""
    script = Path(script).resolve()
    files = dependency_files(script)
    stamp = tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in files)
    return _cached_fingerprint(str(script), stamp)
