"""Shared helper of the CLI tests: run ``spinlin.cli.main`` in-process and capture its output."""

from spinlin import cli


def run(capsys, *argv):
    """Run ``main(argv)``; return (exit status, stdout, stderr)."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err
