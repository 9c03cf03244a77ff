"""The scripts' generated blocks: each docs page a script writes into has its markers, and
replacing a block keeps the rest of the page byte for byte."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# scripts/ is not a package and not put on sys.path (its module names are generic)
_spec = importlib.util.spec_from_file_location("doc_blocks", ROOT / "scripts" / "doc_blocks.py")
assert _spec is not None and _spec.loader is not None
doc_blocks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(doc_blocks)
MissingBlockError, link, markers, replace_block = (
    doc_blocks.MissingBlockError,
    doc_blocks.link,
    doc_blocks.markers,
    doc_blocks.replace_block,
)

# (page, block, script that writes it)
BLOCKS = [
    ("benchmark.md", "benchmark-table", "benchmark_suite.py"),
    ("benchmark.md", "benchmark-physics", "benchmark_physics.py"),
    ("physics.md", "physics-table", "physics_table.py"),
    ("real-arms.md", "real-arms-table", "real_arms.py"),
]


@pytest.mark.parametrize(("page", "block", "script"), BLOCKS)
def test_each_script_finds_its_block(page, block, script):
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    start, end = markers(block)
    assert text.count(start) == 1 and text.count(end) == 1 and text.index(start) < text.index(end)
    assert f'"{block}"' in (ROOT / "scripts" / script).read_text(encoding="utf-8")


def test_replace_block_keeps_the_rest(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# T\n\n<!-- b:start -->\nold\n<!-- b:end -->\n\ntail\n", encoding="utf-8")
    replace_block(page, "b", "\nnew | table\n\n")
    assert page.read_text(encoding="utf-8") == "# T\n\n<!-- b:start -->\nnew | table\n<!-- b:end -->\n\ntail\n"
    replace_block(page, "b", "new | table")  # idempotent
    assert page.read_text(encoding="utf-8").count("new | table") == 1


BAD = ["no markers\n", "<!-- b:end -->\n<!-- b:start -->\n", "<!-- b:start -->\n" * 2 + "<!-- b:end -->\n"]


@pytest.mark.parametrize("text", BAD)
def test_replace_block_refuses_a_page_without_one_ordered_pair(tmp_path, text):
    page = tmp_path / "p.md"
    page.write_text(text, encoding="utf-8")
    with pytest.raises(MissingBlockError, match="needs exactly one <!-- b:start -->"):
        replace_block(page, "b", "x")
    assert page.read_text(encoding="utf-8") == text


def test_link_is_relative_to_the_page():
    assert link(ROOT / "docs" / "benchmark" / "table.md", ROOT / "docs" / "benchmark.md") == (
        "[docs/benchmark/table.md](benchmark/table.md)"
    )
