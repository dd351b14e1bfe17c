"""spinlin.report.tables.run_study: the main() of every analysis script (bad input is one line on stderr and exit
status 2, a traceback only with --debug, Ctrl-C 130)."""

import argparse
from pathlib import Path

import pytest
from analysis_helpers import load_analysis

from spinlin.errors import InputError
from spinlin.report.tables import run_study


class _RW:
    out_dir = Path("OUT")
    figures = ["a.png"]


def _parse(argv):
    p = argparse.ArgumentParser()
    p.add_argument("--debug", action="store_true")
    p.add_argument("--quiet", action="store_true")
    return p.parse_args(argv)


def test_outcomes(capsys):
    assert run_study("p", [], _parse, lambda a: (_RW(), "2 s")) == 0
    assert capsys.readouterr().out.strip() == "wrote OUT/report.md, OUT/data.json and 1 figures (2 s)"
    assert run_study("p", ["--quiet"], _parse, lambda a: (_RW(), None)) == 0
    assert capsys.readouterr().out == ""

    def bad(args):
        raise InputError("dt", -1, "must be > 0\n  s")

    assert run_study("p", [], _parse, bad) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("p: error: ") and "dt" in err[0]
    with pytest.raises(InputError):
        run_study("p", ["--debug"], _parse, bad)

    def stop(args):
        raise KeyboardInterrupt

    assert run_study("p", [], _parse, stop, interrupted="resume with --resume") == 130
    assert capsys.readouterr().err.strip() == "resume with --resume"
    assert run_study("p", ["--nope"], _parse, lambda a: (_RW(), None)) == 2  # argparse's exit status


def test_scripts_that_had_no_error_handling(tmp_path, capsys):
    """special_cases and zhang2019_monospinner printed a traceback (or argparse's usage block) on bad input."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    mod = load_analysis("special_cases")
    assert mod.main(["--draws", "1", "--out", str(blocker / "sub")]) == 2  # cannot create a directory in a file
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("special_cases: error: ")
    mono = load_analysis("zhang2019_monospinner")
    assert mono.main(["--bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("zhang2019_monospinner: error: ") and "--bogus" in err[0]
