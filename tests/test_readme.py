"""The README's Python examples run as written (in a temporary folder); see tests/doc_examples.py
for which blocks run and how to mark one that does not."""

from pathlib import Path

import pytest
from doc_examples import python_examples, run

pytestmark = pytest.mark.slow  # runs the README's examples

README = Path(__file__).resolve().parents[1] / "README.md"
EXAMPLES = python_examples(README)


def test_readme_has_a_python_example():
    assert len(EXAMPLES) >= 1


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda e: e.name)
def test_readme_python_block_runs(example, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run(example)
