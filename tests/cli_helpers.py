"""Running the command line in-process for the hardening tests: its exit code (argparse's
refusals exit through SystemExit) and its one-line refusal on stderr."""

from __future__ import annotations

from filtered_ik.cli import main


def cli(argv: list[str]) -> int:
    """``filtered_ik.cli.main(argv)`` in-process: its exit code, also when argparse exits."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def one_line_error(capsys) -> str:
    """The one ``error:`` line on stderr (asserted: exactly one, and no traceback)."""
    err = capsys.readouterr().err.strip().splitlines()
    errors = [ln for ln in err if "error:" in ln]
    assert len(errors) == 1 and "Traceback" not in "\n".join(err), err
    return errors[0]
