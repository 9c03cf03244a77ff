#!/usr/bin/env python3
"""The benchmark's readings, generated from its tables into the docs pages (and the README block).

    python scripts/benchmark_claims.py [--docs docs] [--readme README.md] [--check]

Reads the tables the suite scripts wrote (``docs/benchmark/table.csv``: scripts/benchmark_suite.py;
``docs/benchmark_physics/table.csv``: scripts/benchmark_physics.py; ``docs/benchmark_physics/stops.csv``:
scripts/servo_stops.py; ``docs/benchmark_families/table.csv``: scripts/benchmark_families.py) and
writes the sentences of :mod:`filtered_ik.experiments.benchmark.claims` between the markers of
:data:`BLOCKS`. The README's block (``readme-claims``) is written only where the README has its
markers; it is also kept on docs/benchmark.md, from where it can be pasted. ``--check`` writes
nothing and exits 1 when a block differs from what the tables give (what the test does).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from doc_blocks import DOCS, ROOT, markers, replace_block

from filtered_ik.experiments.benchmark import claims


def _csv(path: Path) -> Any:
    import pandas as pd

    return pd.read_csv(path, keep_default_na=False, na_values=[""])


def tables(docs: Path) -> dict[str, Any]:
    """The committed tables the readings come from (a missing one: None)."""
    files = {
        "suite": docs / "benchmark" / "table.csv",
        "physics": docs / "benchmark_physics" / "table.csv",
        "stops": docs / "benchmark_physics" / "stops.csv",
        "families": docs / "benchmark_families" / "table.csv",
    }
    out: dict[str, Any] = {k: (_csv(p) if p.exists() else None) for k, p in files.items()}
    run = docs / "benchmark" / "run.json"
    out["suite_run"] = json.loads(run.read_text(encoding="utf-8")) if run.exists() else None
    fam_run = docs / "benchmark_families" / "run.json"
    out["families_run"] = json.loads(fam_run.read_text(encoding="utf-8")) if fam_run.exists() else None
    return out


def runtime(t: dict[str, Any]) -> list[str]:
    """The suite's and the family sweep's run time, from their run.json."""
    out = []
    if t["suite_run"]:
        r = t["suite_run"]
        full = r.get("full_run")
        if full:
            out.append(
                f"A full run of the default suite ({full['runs']} runs, every installed method, commit "
                f"{full['commit']}): {full['elapsed_s']:.0f} s wall ({full['elapsed_s'] / 60:.0f} min) at load "
                f"average {full['load']} on the {r['cores']} cores, {full['cpu_s']:.0f} s of CPU (user + system, "
                f"all worker processes): about {full['cpu_s'] / r['cores'] / 60:.0f} min on {r['cores']} idle "
                "cores, an estimate (CPU time over the cores; not measured idle)."
            )
        out.append(
            f"The tables' run: {r['runs']} rows, {r['elapsed_s']:.0f} s ({r['elapsed_s'] / 60:.1f} min) on "
            f"{r['machine']}, {r['cores']} cores, 2 worker processes"
            + (f", load average (1 / 5 / 15 min, at the end) {r['load_average']}" if r.get("load_average") else "")
            + (f"; {r['reused']}" if r.get("reused") else "")
            + " (docs/benchmark/run.json)."
        )
    if t["families_run"]:
        r = t["families_run"]
        n = len(t["families"]) if t["families"] is not None else r["runs"]
        out.append(
            f"The family sweep ({r.get('paths', '?')} paths per family): {n} rows"
            + (
                f"; {r['parts']}"
                if r.get("parts")
                else f", {r['elapsed_s']:.0f} s ({r['elapsed_s'] / 60:.1f} min)"
            )
            + " (docs/benchmark_families/run.json)."
        )
    return out


#: (page under docs/, block name, generator of its lines from the tables)
BLOCKS: list[tuple[str, str, Callable[[dict[str, Any]], list[str]]]] = [
    ("benchmark.md", "benchmark-claims", lambda t: claims.suite_claims(t["suite"])),
    ("benchmark.md", "map-claims", lambda t: claims.map_claims(t["suite"])),
    ("benchmark.md", "readme-claims", lambda t: claims.readme_claims(t["suite"], t["families"])),
    ("physics-benchmark.md", "physics-claims", lambda t: claims.physics_claims(t["physics"])),
    ("physics-benchmark.md", "stops-claims", lambda t: claims.stops_claims(t["stops"])),
    ("physics-benchmark.md", "families-claims", lambda t: claims.family_claims(t["families"])),
    ("physics-benchmark.md", "suite-runtime", runtime),
]


def generated(docs: Path = DOCS) -> dict[tuple[str, str], str]:
    """(page, block) → the block's text as the committed tables give it."""
    t = tables(docs)
    return {(page, name): "\n".join(make(t)).strip() for page, name, make in BLOCKS}


def current(page: Path, name: str) -> str | None:
    """The text between the markers of ``name`` in ``page`` (None without the markers)."""
    start, end = markers(name)
    text = page.read_text(encoding="utf-8")
    if start not in text or end not in text:
        return None
    return text.split(start, 1)[1].split(end, 1)[0].strip()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docs", type=Path, default=DOCS, help="docs folder [docs/]")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md", help="README with a readme-claims block")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block is stale")
    a = ap.parse_args()
    blocks = generated(a.docs)
    targets = [(a.docs / page, name, text) for (page, name), text in blocks.items()]
    if a.readme.exists() and current(a.readme, "readme-claims") is not None:
        targets.append((a.readme, "readme-claims", blocks[("benchmark.md", "readme-claims")]))
    stale = []
    for page, name, text in targets:
        if current(page, name) != text:
            stale.append(f"{page}: {name}")
            if not a.check:
                replace_block(page, name, text)
    for s in stale:
        print(("stale: " if a.check else "updated: ") + s, file=sys.stderr)
    print(blocks[("benchmark.md", "readme-claims")])
    return 1 if (a.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
