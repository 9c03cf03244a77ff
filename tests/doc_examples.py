"""The runnable Python examples of a Markdown page (the README, the docs pages).

Every block fenced with a line ```` ```python ```` at the start of a line is an example that a
test runs as written, on its own, in a temporary folder. A block that is not meant to run
(a fragment, a registry line, pseudo-code) is marked in one of two ways:

* the line ``<!-- not-runnable -->`` as the last non-blank line before the fence (invisible on
  the site, keeps the highlighting), or
* the fence ```` ```python-norun ```` (shown without highlighting).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

NOT_RUNNABLE = "<!-- not-runnable -->"
_FENCE = re.compile(r"^(`{3,}|~{3,})\s*([\w+-]*)")


@dataclass(frozen=True)
class Example:
    """One runnable block: its page, the line of its opening fence (1-based) and its code."""

    page: Path
    line: int
    code: str

    @property
    def name(self) -> str:
        return f"{self.page.name}:{self.line}"


def python_examples(page: Path) -> list[Example]:
    """The page's runnable ```python blocks, in page order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    examples: list[Example] = []
    i = 0
    while i < len(lines):
        opening = _FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        fence, lang = opening.groups()
        end = next(
            (k for k in range(i + 1, len(lines)) if lines[k].startswith(fence[0] * len(fence))
             and not lines[k].strip(fence[0]).strip()),
            len(lines),
        )  # fmt: skip
        before = next((lines[k].strip() for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        if lang == "python" and before != NOT_RUNNABLE:
            examples.append(Example(page, i + 1, "\n".join(lines[i + 1 : end]) + "\n"))
        i = end + 1
    return examples


def run(example: Example) -> None:
    """Execute the example in a fresh namespace (the caller sets the working folder)."""
    exec(compile(example.code, example.name, "exec"), {"__name__": "__main__"})
