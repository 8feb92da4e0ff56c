"""Which code a run ran: ``code_digest()``, a fingerprint of the package's source.

The sources are read when ``gatevision`` is first imported (``snapshot``, from
``gatevision/__init__.py``; a few ms), so the digest names the code of the process's
start, not whatever is on disk when a long run first asks for it. Editing the package while
a run is going is unsafe anyway: modules imported later load the edited files."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

_ROOT = Path(__file__).parent
_SOURCES: dict[str, bytes] | None = None
_DIGEST: str | None = None


def snapshot() -> None:
    """Read every regular, non-hidden ``.py`` file under the package (editor lock files such as
    ``.#name.py`` and symlinks are skipped). Called once, at import."""
    global _SOURCES
    if _SOURCES is None:
        _SOURCES = {f.relative_to(_ROOT).as_posix(): f.read_bytes() for f in source_files(_ROOT)}


def source_files(root: Path) -> list[Path]:
    """The regular ``.py`` files under ``root``, in path order, none hidden or in a hidden folder
    and no symlink (an editor's lock file ``.#name.py`` is a dangling one)."""
    return sorted(f for f in root.rglob("*.py") if f.is_file() and not f.is_symlink()
                  and not any(part.startswith(".") for part in f.relative_to(root).parts))


def _without_docstrings(source: bytes) -> str:
    """The module's syntax tree without docstrings (``ast.dump`` holds no comments or line
    numbers), so an edit of the prose alone keeps the digest."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def code_digest() -> str:
    """The first 16 hex digits of a SHA-256 over the package's modules (relative path and syntax
    tree without docstrings or comments, in path order), as read at import: a robustness-suite
    cell or a main-job evaluation row is reused only at the same code, so a folder reused across
    commits never mixes code versions (session 45 saw cells of identical keys move by 1-2
    episodes at newer code)."""
    global _DIGEST
    if _DIGEST is None:
        snapshot()
        h = hashlib.sha256()
        for name, source in _SOURCES.items():
            h.update(name.encode() + b"\0" + _without_docstrings(source).encode() + b"\0")
        _DIGEST = h.hexdigest()[:16]
    return _DIGEST
