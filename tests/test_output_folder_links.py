"""Names filtered-ik picks inside an output folder never follow a planted symbolic link:
one clear OutputError, the link's target unchanged (filtered_ik.atomic, inside=...)."""

import os
from pathlib import Path

import pytest

from filtered_ik.atomic import check_names, make_folder, move_into, write_atomic
from filtered_ik.cli import main
from filtered_ik.errors import OutputError
from filtered_ik.experiments import paper
from filtered_ik.experiments.benchmark import suite, sweep

VICTIM_TEXT = "precious\n"


@pytest.fixture
def victim(tmp_path):
    v = tmp_path / "victim"
    v.mkdir()
    (v / "file").write_text(VICTIM_TEXT)
    return v


def _unchanged(victim: Path) -> bool:
    return (victim / "file").read_text() == VICTIM_TEXT and sorted(p.name for p in victim.iterdir()) == ["file"]


def _text(s):
    return lambda p: Path(p).write_text(s)


def test_a_planted_link_at_a_picked_name_is_refused(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()
    (out / "table.csv").symlink_to(victim / "file")
    with pytest.raises(OutputError, match=r"symbolic link .* never followed"):
        write_atomic(out / "table.csv", _text("x"), "benchmark CSV", inside=out)
    assert _unchanged(victim) and (out / "table.csv").is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["table.csv"]  # no temporary file left


def test_a_dangling_link_a_fifo_and_a_linked_subfolder_are_refused(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.json").symlink_to(victim / "new-file")
    os.mkfifo(out / "b.json")
    (out / "plots").symlink_to(victim)
    for name in ("a.json", "b.json", "plots/x.png"):
        with pytest.raises(OutputError, match="never followed"):
            write_atomic(out / name, _text("x"), "output", inside=out)
    with pytest.raises(OutputError, match="never followed"):
        make_folder(out, out / "plots")
    assert _unchanged(victim)


def test_a_hard_link_is_replaced_not_written_through(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()
    os.link(victim / "file", out / "run.json")
    write_atomic(out / "run.json", _text("new"), "run info", inside=out)
    assert (out / "run.json").read_text() == "new" and _unchanged(victim)


def test_a_user_named_folder_that_is_a_link_is_followed_and_an_existing_file_keeps_its_mode(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "named").symlink_to(real)  # the user named it: fine
    (real / "t.csv").write_text("old")
    (real / "t.csv").chmod(0o640)
    write_atomic(tmp_path / "named" / "t.csv", _text("new"), inside=tmp_path / "named")
    assert (real / "t.csv").read_text() == "new" and (real / "t.csv").stat().st_mode & 0o777 == 0o640


def test_a_name_swapped_for_a_link_while_writing_never_reaches_the_victim(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()

    def racing_writer(p):
        (tmp,) = [q for q in out.iterdir() if q.name.endswith(".tmp")]
        tmp.unlink()
        tmp.symlink_to(victim / "file")  # the attacker wins the race for the temporary name
        Path(p).write_text("ours")

    with pytest.raises(OutputError, match="replaced while it was written"):
        write_atomic(out / "series.json", racing_writer, "series", inside=out)
    assert _unchanged(victim) and not (out / "series.json").exists()


def test_a_folder_planted_where_a_file_goes_is_refused_before_any_work(tmp_path):
    out = tmp_path / "out"
    (out / "table.csv").mkdir(parents=True)
    (out / "plots").mkdir()
    check_names(out, ["plots"], folders=["plots"])
    with pytest.raises(OutputError, match="a folder, not a file"):
        check_names(out, ["table.csv", "plots"], folders=["plots"])


def test_check_names_refuses_before_any_work(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()
    check_names(out, ["table.csv"])  # nothing there: fine
    (out / "table.csv").symlink_to(victim / "file")
    with pytest.raises(OutputError, match="never followed"):
        check_names(out, ["table.md", "table.csv"])


@pytest.mark.parametrize("name", suite.OUTPUT_NAMES)
def test_benchmark_refuses_a_planted_link_for_every_name_before_the_sweep(
    tmp_path, victim, capsys, monkeypatch, name
):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim / "file" if "." in name else victim)
    monkeypatch.setattr(suite, "run_sweep", lambda *a, **k: pytest.fail("the sweep ran"))
    argv = ["benchmark", "--out", str(out), "--methods", "dls", "--scenarios", "zebra_zero:approach", "--no-map"]
    assert main([*argv, "--variants", "clean"]) == 2
    err = capsys.readouterr().err
    assert "never followed" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _unchanged(victim)


@pytest.fixture(scope="module")
def tiny_results():
    specs = sweep.default_specs(["dls"], ["zebra_zero:approach"], with_map=False, variants=("clean",))
    return sweep.run_sweep(specs)


@pytest.mark.slow
@pytest.mark.parametrize("name", suite.OUTPUT_NAMES)
def test_benchmark_writers_refuse_a_link_planted_after_the_check(tmp_path, victim, tiny_results, name):
    """The write itself refuses (a link planted between the early check and the write)."""
    out = tmp_path / "out"
    out.mkdir()
    if name in ("table.md", "plots"):
        sweep.write_results(tiny_results, out)
    (out / name).symlink_to(victim / "file" if "." in name else victim)
    with pytest.raises(OutputError, match="never followed"):
        sweep.write_results(tiny_results, out)
        suite.write_report(out)
    assert _unchanged(victim)


PAPER_NAMES = [
    *(f"trajectory_{k}{tail}" for k in (1, 2, 3) for tail in ("_filtered.csv", "_dls.csv", ".png", ".html")),
    "summary.md",
]


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER_NAMES)
def test_paper_refuses_a_planted_link_for_every_name_before_running(tmp_path, victim, capsys, monkeypatch, name):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim / "file")
    monkeypatch.setattr(paper, "run_method", lambda *a, **k: pytest.fail("a run started"))
    assert main(["paper", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "never followed" in err and len(err.strip().splitlines()) == 1
    assert _unchanged(victim)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["trajectory_2_dls.csv", "trajectory_3.png", "trajectory_1.html", "summary.md"])
def test_paper_writers_refuse_a_link_planted_after_the_check(tmp_path, victim, monkeypatch, name):
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim / "file")
    monkeypatch.setattr(paper, "check_names", lambda *a, **k: None, raising=False)
    import filtered_ik.atomic as atomic

    monkeypatch.setattr(atomic, "check_names", lambda *a, **k: None)
    with pytest.raises(OutputError, match="never followed"):
        paper.run_paper(out, duration=0.05, html=name.endswith(".html"), workers=1)
    assert _unchanged(victim)


def test_move_into_never_follows_a_planted_link(tmp_path, victim):
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    (out / "plots").symlink_to(victim)
    (out / "sub" / "t.csv").symlink_to(victim / "file")
    staged = tmp_path / "staged"
    staged.write_text("result")
    with pytest.raises(OutputError, match="never followed"):
        move_into(staged, out, out / "plots" / "x.png")
    move_into(staged, out, out / "sub" / "t.csv")  # the planted link itself is replaced
    assert (out / "sub" / "t.csv").read_text() == "result" and not (out / "sub" / "t.csv").is_symlink()
    assert _unchanged(victim)


@pytest.mark.slow
def test_benchmark_refuses_a_link_planted_during_the_sweep(tmp_path, victim, tiny_results, monkeypatch):
    """The race: the folder is clean when checked; plots/ becomes a link while the sweep runs."""
    out = tmp_path / "out"
    out.mkdir()

    def sweep_and_plant(*args, **kwargs):
        (out / "plots").symlink_to(victim)
        return tiny_results

    monkeypatch.setattr(suite, "run_sweep", sweep_and_plant)
    with pytest.raises(OutputError, match="never followed"):
        suite.run_benchmark(out, ["dls"], ["zebra_zero:approach"], variants=["clean"], with_map=False)
    assert _unchanged(victim)


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/usr/bin/chromium"), reason="chromium not installed")
def test_a_screenshot_never_writes_through_a_planted_link(tmp_path, victim):
    from filtered_ik.viz.screenshot import screenshot

    page = tmp_path / "page.html"
    page.write_text("<html><body style='background:#f00'>x</body></html>")
    out = tmp_path / "out"
    out.mkdir()
    (out / "viewer.png").symlink_to(victim / "file")
    with pytest.raises(OutputError, match="never followed"):
        screenshot(page, out / "viewer.png", inside=out, timeout=60)
    assert _unchanged(victim)
    png = screenshot(page, tmp_path / "plain.png", timeout=60)  # Chromium writes in private, then moved
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="lchown to another uid needs root")
def test_an_output_folder_that_is_another_users_link_is_refused(tmp_path, victim):
    (tmp_path / "results").symlink_to(victim)
    os.lchown(tmp_path / "results", 65534, 65534)  # planted in /tmp by another user
    with pytest.raises(OutputError, match="owned by uid 65534"):
        write_atomic(tmp_path / "results" / "summary.md", _text("x"), inside=tmp_path / "results")
    with pytest.raises(OutputError, match="owned by uid 65534"):
        check_names(tmp_path / "results", ["summary.md"])  # before any run
    assert _unchanged(victim)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="lchown to another uid needs root")
def test_a_user_named_output_that_is_another_users_link_is_refused(tmp_path, victim, capsys):
    trap = tmp_path / "x.csv"
    trap.symlink_to(victim / "file")
    os.lchown(trap, 65534, 65534)
    argv = ["run", "--trajectory", "circle", "--duration", "0.02", "--csv", str(trap)]
    assert main(argv) == 2
    assert "owned by uid 65534" in capsys.readouterr().err and _unchanged(victim)
    os.lchown(trap, os.geteuid(), os.getegid())  # the user's own link: followed, as documented
    write_atomic(trap, _text("mine"))
    assert (victim / "file").read_text() == "mine" and trap.is_symlink()
