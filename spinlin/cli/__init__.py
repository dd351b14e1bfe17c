"""Command-line interface of spinlin (console script ``spinlin``; also ``python -m spinlin``).

Subcommands (``VEHICLE`` is a catalogue name or the path of a vehicle TOML file)::

    spinlin vehicles [--toml NAME]                        catalogue table (or one vehicle as TOML)
    spinlin hover VEHICLE [--all]                         relaxed hover (SPEC §3)
    spinlin linearize VEHICLE [--reduced] [--motor] [--dt DT]   A, B (SPEC §4)
    spinlin controllability VEHICLE                       PBH, full and reduced (SPEC §4)
    spinlin lqr VEHICLE [--dt DT]                         LQR gain (SPEC §5)
    spinlin simulate VEHICLE --controller C [...]         closed-loop simulation (SPEC §5-§7)
    spinlin simulate --reference-yaml FILE [--no-noise]   a parameter file of the reference simulator (SPEC §7)
    spinlin saturation VEHICLE [--sigma-actuator S ...]   saturation probability per step (SPEC §5)
    spinlin sweep --study S --vehicle V --param NAME=a:b:n --seed N --out DIR   resumable grid / Monte Carlo sweep
    spinlin benchmark [--scenario S] [--size smoke|quick|full]                LQR vs MNV benchmark scenarios (issue #5)

``simulate`` can also write the recorded arrays (``--out PATH.npz``) and a figure
(``--figure PATH.png``); see ``spinlin simulate --help`` for the ``--initial`` keys.

Every subcommand prints aligned human-readable tables (units in the headers) by
default, or exactly one JSON object on stdout with ``--json``.  Bad input (unknown
vehicle, invalid TOML, bad option value, no hover or a hover the actuator cannot
hold (f_bar outside [f_min, f_max]), not stabilisable, unreadable or unwritable
file, a sweep resumed with other inputs) prints exactly one line
``spinlin: error: ...`` on stderr, writes no output file and exits with status 2; ``--debug`` re-raises the exception instead.  ``--json`` and ``--debug``
may be given before or after the subcommand.

The text tables round numbers for reading (and show entries of A and B below
``1e-12`` times the matrix norm as ``0``); the JSON output carries full double
precision and is what scripts should consume.

Modules: :mod:`~spinlin.cli.parser` (the options), one module per command group
(:mod:`~spinlin.cli.vehicle_cmds`, :mod:`~spinlin.cli.simulate`, :mod:`~spinlin.cli.saturation`,
:mod:`~spinlin.cli.sweep`, :mod:`~spinlin.cli.benchmark`) returning ``(json_object, text)``, and
this module: dispatch and the exit-status contract.  The domain logic is the library's.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Callable, Sequence

from ..report import to_jsonable
from .benchmark import run_benchmark
from .common import PROG
from .parser import build_parser, parse_args
from .saturation import run_saturation
from .simulate import run_simulate
from .sweep import run_sweep_cmd
from .vehicle_cmds import run_controllability, run_hover, run_linearize, run_lqr, run_vehicles

__all__ = ["build_parser", "parse_args", "main", "PROG", "EXIT_BAD_INPUT"]

#: Exit status for bad input (same as argparse's usage errors).
EXIT_BAD_INPUT = 2

_COMMANDS: dict[str, Callable[[argparse.Namespace], tuple[dict, str]]] = {
    "vehicles": run_vehicles,
    "hover": run_hover,
    "linearize": run_linearize,
    "controllability": run_controllability,
    "lqr": run_lqr,
    "simulate": run_simulate,
    "saturation": run_saturation,
    "sweep": run_sweep_cmd,
    "benchmark": run_benchmark,
}


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    if isinstance(exc, OSError) and not msg:
        msg = type(exc).__name__
    return msg or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``spinlin`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input (one ``spinlin: error: ...`` line on
        stderr) or on a usage error (argparse's message).

    Raises
    ------
    Exception
        With ``--debug``, the original exception instead of the error line.
    """
    try:
        args = parse_args(argv)
    except SystemExit as exc:  # usage error (2) or --help / --version (0)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else EXIT_BAD_INPUT)
    try:
        obj, text = _COMMANDS[args.command](args)
    except (ValueError, OSError) as exc:  # SpinlinError subclasses ValueError
        if args.debug:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        print(json.dumps(to_jsonable(obj), allow_nan=False) if args.json else text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. ``spinlin linearize monospinner | head``
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        except OSError:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
