"""The Python examples of the docs pages run as written, each block on its own, in a temporary
folder: every ```python block of docs/**/*.md except those marked not runnable (the
convention is in tests/doc_examples.py and docs/testing.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from doc_examples import NOT_RUNNABLE, python_examples, run

DOCS = Path(__file__).resolve().parents[1] / "docs"
# pages whose examples a test of their own runs (with the set-up they need)
OWN_TEST = {"adding-a-controller.md": "tests/test_docs.py"}
PAGES = sorted(p for p in DOCS.rglob("*.md") if p.relative_to(DOCS).as_posix() not in OWN_TEST)
EXAMPLES = [e for page in PAGES for e in python_examples(page)]


def test_the_usage_pages_have_examples():
    pages = {e.page.name for e in EXAMPLES}
    assert {"quickstart.md", "physics.md"} <= pages


@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=lambda e: e.name)
def test_docs_python_block_runs(example, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run(example)


def test_marked_blocks_are_skipped_and_the_rest_found(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "text\n\n```python\nx = 1\n```\n\n"
        f"{NOT_RUNNABLE}\n\n```python\nraise SystemExit\n```\n\n"
        "```python-norun\nraise SystemExit\n```\n\n"
        "````md\n```python\nraise SystemExit\n```\n````\n\n"  # an example of an example
        "```sh\necho hi\n```\n\n```python\ny = 2\n```\n",
        encoding="utf-8",
    )
    found = python_examples(page)
    assert [e.code for e in found] == ["x = 1\n", "y = 2\n"]
    assert [e.line for e in found] == [3, 27]
