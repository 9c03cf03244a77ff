"""The benchmark's readings are its tables': every generated block on the docs pages (and the
README's, where it has one) is what scripts/benchmark_claims.py makes of the committed tables, the
results sections hold no hand-written figure outside those blocks, and the wording follows the
numbers (a table where another method wins makes a sentence that says so)."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import pytest

pd = pytest.importorskip("pandas")

from filtered_ik.experiments.benchmark import claims  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(ROOT / "scripts"))  # benchmark_claims imports doc_blocks beside it
_spec = importlib.util.spec_from_file_location("benchmark_claims", ROOT / "scripts" / "benchmark_claims.py")
assert _spec is not None and _spec.loader is not None
script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(script)
sys.path.remove(str(ROOT / "scripts"))

#: The results sections of the benchmark pages: (page, section heading). Their hand-written text
#: may carry settings (below), not results: those are generated.
RESULTS_SECTIONS = [
    ("benchmark.md", "## What it shows"),
    ("benchmark.md", "## On the physics plant"),
    ("benchmark.md", "## The Γ × dt maps"),
    ("physics-benchmark.md", "## What the numbers say"),
    ("physics-benchmark.md", "## The default suite"),
    ("physics-benchmark.md", "## Many paths per scenario"),
]
#: Figures allowed in hand-written text there: the settings of the runs, not their results.
SETTINGS = [
    "dt = 1 ms", "λ = 5 1/s", "10 Hz", "σ = 5e-4 rad", "3 ticks", "±0.3 rad", "30 %", "±45°", "×0.6–1.5",
    "2–20 %", "30 per family", "--first-seed 100", '"ur5:wrist-pass", 30', "(\"seed\", k)", "--effort-scale 0.5",
    "panda_joint4", "exit status 1", "1 kHz",
]  # fmt: skip


@pytest.mark.slow
def test_every_block_is_what_the_committed_tables_give():
    blocks = script.generated(DOCS)
    assert len(blocks) == len(script.BLOCKS)
    for (page, name), text in blocks.items():
        assert text, f"{page}: {name} is empty: its table is missing"
        got = script.current(DOCS / page, name)
        assert got is not None, f"docs/{page} lacks the {name} markers"
        assert got == text, f"docs/{page}: {name} is stale: run python scripts/benchmark_claims.py"


@pytest.mark.slow
def test_the_readme_block_is_the_generated_one():
    readme = script.current(ROOT / "README.md", "readme-claims")
    assert readme is not None, "the README lost its readme-claims block (paste it from docs/benchmark.md)"
    assert readme == script.generated(DOCS)[("benchmark.md", "readme-claims")]


def _section(text: str, heading: str) -> str:
    level = heading.split(" ")[0]
    body = text.split(heading + "\n", 1)[1]
    return re.split(rf"\n{level} ", body, maxsplit=1)[0]


@pytest.mark.parametrize(("page", "heading"), RESULTS_SECTIONS)
def test_results_sections_have_no_hand_written_figures(page, heading):
    text = _section((DOCS / page).read_text(encoding="utf-8"), heading)
    text = re.sub(r"<!-- ([\w-]+):start -->.*?<!-- \1:end -->", "", text, flags=re.S)  # generated
    text = re.sub(r"!?\[[^\]]*\]\([^)]*\)", "", text)  # links and images (file names)
    text = re.sub(r"`[^`]*`", "", text)  # commands, file and column names
    text = " ".join(text.split())
    for setting in SETTINGS:
        text = text.replace(setting, "")
    figures = re.findall(r"[^\s]*\d[^\s]*", text)
    assert not figures, f"docs/{page} {heading}: hand-written figures {figures}: generate them from a table"


def _row(method, scenario, variant, rms, speed, status="ok", fault="", t=math.nan, group="suite"):
    return {
        "group": group, "method": method, "scenario": scenario, "variant": variant, "status": status,
        "fault": fault, "fault_joint": "j1" if fault else "", "fault_time_s": t, "rms_error_m": rms,
        "peak_joint_speed": speed, "us_per_step": 5.0,
    }  # fmt: skip


def test_the_wording_follows_the_numbers():
    rows = [
        _row("filtered", "a:x", "clean", 1e-3, 1.0),
        _row("dls", "a:x", "clean", 2e-3, 5.0),
        _row("filtered", "b:y", "clean", 3e-3, 1.0),
        _row("dls", "b:y", "clean", 1e-3, 0.5),
        _row("pinv", "b:y", "clean", 3.01e-3, 9.0),  # within 1 %: a tie, not a loss for pinv's sake
    ]
    df = pd.DataFrame(rows)
    text = "\n".join(claims.suite_claims(df))
    assert "the lowest RMS error on 1 of the 2 scenarios (`a:x`)" in text
    assert "- `a:x`: lowest RMS error, 1 mm; the lowest peak joint speed, 1 rad/s; highest: DLS, 5 rad/s." in text
    assert "- `b:y`: RMS error 3 mm, rank 2 of 3 (lowest: DLS, 1 mm; ours 3 × that)" in text
    df.loc[1, "rms_error_m"] = 0.5e-3  # DLS now beats us on a:x too: the sentence changes with it
    assert "the lowest RMS error on 0 of the 2 scenarios" in "\n".join(claims.suite_claims(df))


def test_faults_and_the_fewest():
    rows = [
        _row("filtered", "a:x", "physics", 1e-3, 1.0),
        _row("dls", "a:x", "physics", math.nan, 1.0, "fault: torque rate", "torque rate", 3.2),
        _row("filtered", "b:y", "physics", 1e-3, 1.0),
        _row("dls", "b:y", "physics", 2e-4, 1.0),
    ]
    df = pd.DataFrame(rows)
    text = "\n".join(claims.physics_claims(df))
    assert "filtered inverse 0, DLS 1 — the filtered inverse alone has the fewest (0 of 2)" in text
    assert "- `a:x`: 1 of 2 runs faulted at t = 3.200 s (torque rate 1)" in text
    assert (
        "- `b:y`: no method faulted; the filtered inverse finished, RMS error 1 mm; finished closer: DLS 0.2 mm."
        in (text)
    )
    df.loc[2, ["status", "fault", "fault_time_s"]] = ["fault: joint speed", "joint speed", 1.0]
    assert "the fewest: filtered inverse and DLS (1 of 2)" in "\n".join(claims.physics_claims(df))


def test_family_wins_ties_and_losses_use_the_reseeding_band():
    rows = []
    for k in range(4):
        ours = 1e-3 * (1 + k)
        rows.append(_row("filtered", "f:z", "noise", ours, 1.0, group="family") | {"path_seed": float(k)})
        for r in (1, 2):  # re-seeds: ±1 % spread, the tie band
            again = _row("filtered", "f:z", "noise", ours * (1 + 0.005 * r), 1.0, group="reseed")
            rows.append(again | {"path_seed": float(k)})
        other = ours * (0.5 if k < 3 else 1.001)  # wins 3 paths, ties the last
        rows.append(_row("dls", "f:z", "noise", other, 1.0, group="family") | {"path_seed": float(k)})
    (line,) = claims.family_claims(pd.DataFrame(rows))
    assert "(4 paths, tie band 1 %)" in line and "DLS 1.25 mm (3 / 1 / 0)" in line
    assert "More accurate than the filtered inverse on most paths: DLS." in line


@pytest.mark.parametrize(
    "name", ["benchmark_suite", "benchmark_physics", "servo_stops", "benchmark_families", "benchmark_claims"]
)
def test_the_scripts_that_make_the_tables_import(name, monkeypatch):
    # each script's imports resolve (a moved module breaks the regeneration before any run)
    pytest.importorskip("mujoco")
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
