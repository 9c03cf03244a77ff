"""Replace a generated block of a docs page: the text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``. The scripts that measure results write them into ``docs/`` this way, so
the measured numbers live on the docs pages (not in the README or in docstrings).

    from doc_blocks import replace_block
    replace_block(Path("docs/benchmark.md"), "benchmark-table", text)
"""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


class MissingBlockError(RuntimeError):
    """The page has no ``<!-- NAME:start -->`` … ``<!-- NAME:end -->`` pair to replace."""


def markers(name: str) -> tuple[str, str]:
    """The start and end comments of block ``name``."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def replace_block(page: Path, name: str, text: str) -> None:
    """Put ``text`` between the markers of block ``name`` in ``page`` (the markers are kept).

    Raises MissingBlockError, naming the page and the markers, if the page lacks either one.
    """
    start, end = markers(name)
    content = page.read_text(encoding="utf-8")
    if content.count(start) != 1 or content.count(end) != 1 or content.index(start) > content.index(end):
        raise MissingBlockError(f"{page} needs exactly one {start} … {end} pair (in that order)")
    before, rest = content.split(start, 1)
    _, after = rest.split(end, 1)
    page.write_text(f"{before}{start}\n{text.strip()}\n{end}{after}", encoding="utf-8")


def link(target: Path, page: Path) -> str:
    """A Markdown link from ``page`` to ``target`` (relative, as mkdocs resolves it), labelled by
    the target's path in the repository."""
    target = target.resolve()
    label = target.relative_to(ROOT) if target.is_relative_to(ROOT) else target
    return f"[{label}]({Path(os.path.relpath(target, page.resolve().parent)).as_posix()})"
