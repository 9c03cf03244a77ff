"""``python -m filtered_ik`` and the ``filtered-ik`` console script: the command line.

The CLI module (and through it NumPy, Pinocchio, numba) is imported inside :func:`main`, so a
Ctrl-C during the start-up imports ends like one during a run: one line, exit status 130.
"""

from __future__ import annotations

import sys

EXIT_INTERRUPT = 130  # as the CLI's own (filtered_ik.cli.EXIT_INTERRUPT)


def main() -> int:
    """Entry point of the ``filtered-ik`` console script [exit status]."""
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("filtered-ik: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
