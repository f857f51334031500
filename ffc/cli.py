"""``ffc``: the command line.

Each subcommand lives in :mod:`ffc.commands` and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` and ``outputs`` (the destinations of its
output options and whether each is a folder or a file). Every output is checked
before the command runs; errors from ffcore (and bad files or folders) end the
run with one line on stderr and exit status 2; nothing half written is left
behind, nor an output folder the failed run created and left empty (see
:mod:`ffc.outdir`).

Building the parser loads no numerics (the command modules import them in
their ``run``), so ``ffc --help`` and a bad argument answer at once
(``benchmarks/bench_cli.py``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # SLICOT on several OpenBLAS threads is slow

import argparse  # noqa: E402
import gc  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402

import ffcore  # noqa: E402
from ffcore.errors import FFCoreError  # noqa: E402

from .commands import COMMANDS  # noqa: E402
from .outdir import claimed  # noqa: E402
from .text import plain  # noqa: E402

__all__ = ["main", "entry", "build_parser", "Parser", "NEGATIVE_NUMBER"]

EXIT_ERROR = 2
#: a run whose output pipe closed (`| head`) stopped there: 128 + SIGPIPE, as a shell reports a killed writer
EXIT_BROKEN_PIPE = 141


class Parser(argparse.ArgumentParser):
    """argparse with negative numbers in every form taken as values (``--sample-rate -100e3``, ``--length -5e-4``).

    argparse (before Python 3.13) reads only ``-3`` and ``-.5`` as numbers, so ``-100e3`` became an unknown
    option and the flag said "expected one argument"; the value now reaches the flag's own check, which
    names it. Subcommand parsers are of this class too (``add_subparsers`` takes the parent's class).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


#: what a negative number looks like on the command line: -3, -.5, -2.5e-6, -100E3, -inf
NEGATIVE_NUMBER = re.compile(r"^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity)$", re.IGNORECASE)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="ffc",
        description="Feedforward and iterative learning control for servo stages (Wen & Potsaid).",
    )
    parser.add_argument("--version", action="version", version=f"ffc (ffcore) {ffcore.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    outputs = [(getattr(args, dest), kind) for dest, kind in getattr(args, "outputs", ())
               if getattr(args, dest) is not None]
    try:
        with claimed(outputs):  # checked before the run; folders it created and left empty removed after
            return int(args.func(args) or 0)
    except (FFCoreError, argparse.ArgumentTypeError) as exc:
        print(f"ffc {args.command}: error: {plain(str(exc))}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"ffc {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.: the run was cut short, as SIGPIPE would cut it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when Python flushes at exit
        return EXIT_BROKEN_PIPE


def entry() -> int:
    """The ``ffc`` console script (and ``python -m ffc``): :func:`main`, then the interpreter's exit without a
    last garbage collection over every object of numpy, scipy and matplotlib. ``gc.freeze`` moves them out of
    the collector's reach, so the exit takes about 0.05 s instead of 0.45 s after ``ffc reproduce``'s imports
    (measured; atexit handlers still run, stdout and stderr are flushed, files are closed by then). Tests call
    :func:`main`, which leaves the collector alone."""
    code = main()
    gc.freeze()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
