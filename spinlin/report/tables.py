"""Report helpers: markdown tables and matrices, deterministic ``data.json``, a report writer.

This module is part of the user layer and deliberately free of matplotlib (figures live
in :mod:`spinlin.report.plotting`).  The numeric core never imports it.

Conventions
-----------
- Numbers are rounded **only for display** (markdown); ``data.json`` keeps full double
  precision (``repr`` of the float).
- ``data.json`` is deterministic: keys sorted, fixed indentation, no timestamps, so the
  same inputs give identical bytes.
- JSON conversion (:func:`to_jsonable`): numpy scalars and arrays become Python numbers and
  (nested) lists, complex numbers ``[re, im]``, tuples lists, objects with an ``as_dict()``
  method their dict, non-finite floats (``nan``, ``inf``) ``null`` (strict JSON has no
  infinities), ``-0.0`` becomes ``0.0``.
- Files are written atomically (:mod:`spinlin._io`: temporary file in the same directory, then
  ``os.replace``): a failed write (disk full, file-size limit) leaves the previous file intact, and
  :meth:`ReportWriter.write` replaces ``report.md`` and ``data.json`` together or not at all.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .._io import AtomicFiles, atomic_write_text

__all__ = [
    "OneLineParser",
    "fmt_num",
    "fmt_complex",
    "md_table",
    "md_matrix",
    "to_jsonable",
    "dumps_json",
    "write_json",
    "ReportWriter",
    "run_study",
    "base_study_parser",
]


# --------------------------------------------------------------------------- formatting
def _is_zero_after_format(text: str) -> bool:
    try:
        return float(text) == 0.0
    except ValueError:
        return False


def _fmt_real(x: float, floatfmt: str) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    s = format(x, floatfmt)
    if s.startswith("-") and _is_zero_after_format(s):
        s = s[1:]  # no "-0.000"
    return s


def fmt_complex(z: complex, floatfmt: str = ".4g") -> str:
    """``a ± bi`` (``a`` alone when the imaginary part is exactly zero)."""
    z = complex(z)
    if z.imag == 0.0:
        return _fmt_real(z.real, floatfmt)
    im = _fmt_real(abs(z.imag), floatfmt)
    if z.real == 0.0:
        return ("-" if z.imag < 0 else "") + im + "i"
    return f"{_fmt_real(z.real, floatfmt)} {'-' if z.imag < 0 else '+'} {im}i"


def fmt_num(x: Any, floatfmt: str = ".4g") -> str:
    """Format one table cell: floats with ``floatfmt``, complex as ``a ± bi``, bools as yes/no.

    Parameters
    ----------
    x : object
        Number (Python or numpy), bool, None, string or anything with ``str``.
    floatfmt : str
        ``format`` spec for reals, e.g. ``".4g"``, ``".3f"``, ``".2e"``.
    """
    if x is None:
        return "—"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return _fmt_real(float(x), floatfmt)
    if isinstance(x, (complex, np.complexfloating)):
        return fmt_complex(complex(x), floatfmt)
    return str(x)


def _escape_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]], floatfmt: str | Sequence[str] = ".4g",
             align: str | Sequence[str] | None = None) -> str:
    """A GitHub-flavoured markdown table.

    Parameters
    ----------
    headers : sequence of str
        Column titles.
    rows : iterable of sequences
        Cells; numbers are formatted with :func:`fmt_num`.
    floatfmt : str or sequence of str
        One format for all columns or one per column.
    align : str or sequence of str, optional
        ``"l"``, ``"r"`` or ``"c"`` per column (default: right for numeric columns of the
        first row, left otherwise).

    Returns
    -------
    str
        The table, ending with a newline.

    Examples
    --------
    >>> print(md_table(["x", "y"], [[1.23456, True]], floatfmt=".2f"), end="")
    | x | y |
    |---:|:---|
    | 1.23 | yes |
    """
    headers = list(headers)
    rows = [list(r) for r in rows]
    n = len(headers)
    for i, r in enumerate(rows):
        if len(r) != n:
            raise ValueError(f"md_table: row {i} has {len(r)} cells, expected {n} (headers {headers})")
    fmts = [floatfmt] * n if isinstance(floatfmt, str) else list(floatfmt)
    if len(fmts) != n:
        raise ValueError(f"md_table: {len(fmts)} float formats for {n} columns")
    if align is None:
        first = rows[0] if rows else [None] * n
        align = ["r" if isinstance(c, (int, float, complex, np.number)) and not isinstance(c, (bool, np.bool_)) else "l"
                 for c in first]
    elif isinstance(align, str):
        align = [align] * n
    sep = {"l": ":---", "r": "---:", "c": ":---:"}
    out = ["| " + " | ".join(_escape_cell(str(h)) for h in headers) + " |",
           "|" + "|".join(sep[a] for a in align) + "|"]
    for r in rows:
        out.append("| " + " | ".join(_escape_cell(fmt_num(c, f)) for c, f in zip(r, fmts)) + " |")
    return "\n".join(out) + "\n"


def md_matrix(M: Any, row_labels: Sequence[str] | None = None, col_labels: Sequence[str] | None = None,
              floatfmt: str = ".3f", corner: str = "") -> str:
    """A matrix as a markdown table with optional row/column labels.

    Parameters
    ----------
    M : array_like, shape (n, m) or (n,)
        Real or complex matrix (a vector is shown as one column).
    row_labels, col_labels : sequence of str, optional
        Default: ``1..n`` and ``1..m``.
    floatfmt : str
        Display format.
    corner : str
        Text of the top-left cell.
    """
    A = np.asarray(M)
    if A.ndim == 1:
        A = A[:, None]
    if A.ndim != 2:
        raise ValueError(f"md_matrix: expected a 1-D or 2-D array, got shape {A.shape}")
    n, m = A.shape
    rl = list(row_labels) if row_labels is not None else [str(i + 1) for i in range(n)]
    cl = list(col_labels) if col_labels is not None else [str(j + 1) for j in range(m)]
    if len(rl) != n or len(cl) != m:
        raise ValueError(f"md_matrix: {len(rl)} row / {len(cl)} column labels for a {n}x{m} matrix")
    rows = [[rl[i]] + [A[i, j].item() for j in range(m)] for i in range(n)]
    return md_table([corner] + cl, rows, floatfmt=["s"] + [floatfmt] * m, align=["l"] + ["r"] * m)


# --------------------------------------------------------------------------- JSON
def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` recursively to plain JSON types (see module Notes for the rules)."""
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if not math.isfinite(x):
            return None
        return 0.0 if x == 0.0 else x
    if isinstance(obj, (complex, np.complexfloating)):
        z = complex(obj)
        return [to_jsonable(z.real), to_jsonable(z.imag)]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(x) for x in obj.tolist()] if obj.ndim else to_jsonable(obj.item())
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        items = sorted(obj, key=repr) if isinstance(obj, (set, frozenset)) else obj
        return [to_jsonable(x) for x in items]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "as_dict") and callable(obj.as_dict):
        return to_jsonable(obj.as_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    raise TypeError(f"to_jsonable: cannot convert {type(obj).__name__} {obj!r} to JSON")


def _contains_dict(obj: Any) -> bool:
    if isinstance(obj, dict):
        return True
    return isinstance(obj, list) and any(_contains_dict(x) for x in obj)


def _dump(obj: Any, level: int, width: int) -> str:
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        ind = " " * (level + 1)
        items = [f"{ind}{json.dumps(k, ensure_ascii=False)}: {_dump(obj[k], level + 1, width)}" for k in sorted(obj)]
        return "{\n" + ",\n".join(items) + "\n" + " " * level + "}"
    if isinstance(obj, list):
        if not _contains_dict(obj):
            flat = json.dumps(obj, allow_nan=False, separators=(", ", ": "))
            if len(flat) + level <= width or not any(isinstance(x, list) for x in obj):
                return flat
        if not obj:
            return "[]"
        ind = " " * (level + 1)
        return "[\n" + ",\n".join(ind + _dump(x, level + 1, width) for x in obj) + "\n" + " " * level + "]"
    return json.dumps(obj, allow_nan=False, ensure_ascii=False)


def dumps_json(data: Any, width: int = 120) -> str:
    """Deterministic JSON text of ``data`` (after :func:`to_jsonable`).

    Keys sorted, one-space indentation per level, lists of scalars (matrix rows, ``[re, im]``
    pairs) on one line, nested lists without dicts on one line when they fit in ``width``, full float
    precision (``repr``), strict JSON (no NaN/Infinity), trailing newline.
    """
    return _dump(to_jsonable(data), 0, width) + "\n"


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write :func:`dumps_json` of ``data`` to ``path`` atomically (parent directories created).

    The text is built first (a :func:`to_jsonable` error writes nothing), then written to a
    temporary file beside ``path`` and renamed over it (:func:`spinlin._io.atomic_write_text`).
    """
    p = Path(path)
    atomic_write_text(p, dumps_json(data))
    return p


# --------------------------------------------------------------------------- writer
class ReportWriter:
    """Collects markdown sections, figures and data, then writes ``report.md`` and ``data.json``.

    Parameters
    ----------
    out_dir : path
        Output directory (created).
    title : str
        Level-1 heading of ``report.md``.

    Attributes
    ----------
    data : dict
        Everything that goes into ``data.json`` (converted with :func:`to_jsonable`).
    figures : list of Path
        Figure files registered with :meth:`figure` (absolute paths).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     rw = ReportWriter(d, "Demo")
    ...     rw.section("Numbers")
    ...     rw.table(["a"], [[1.5]])
    ...     rw.data["a"] = 1.5
    ...     md, js = rw.write()
    ...     print(js.read_text(), end="")
    {
     "a": 1.5
    }
    """

    def __init__(self, out_dir: str | os.PathLike, title: str):
        self.out_dir = Path(out_dir).resolve()  # absolute: figure paths stay valid whatever the cwd
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.title = title
        self._parts: list[str] = [f"# {title}\n"]
        self.data: dict[str, Any] = {}
        self.figures: list[Path] = []

    # ---- content
    def section(self, title: str, level: int = 2) -> None:
        """Start a section with a heading of ``level`` (2 = ``##``)."""
        if not 1 <= level <= 6:
            raise ValueError(f"ReportWriter.section: level {level} must be 1..6")
        self._parts.append("#" * level + " " + title + "\n")

    def para(self, text: str) -> None:
        """A paragraph of markdown text."""
        self._parts.append(text.rstrip() + "\n")

    def bullets(self, items: Iterable[str]) -> None:
        """A bulleted list."""
        self._parts.append("".join(f"- {it}\n" for it in items))

    def table(self, headers, rows, floatfmt=".4g", align=None, caption: str | None = None) -> None:
        """A table (:func:`md_table`), optionally preceded by a bold caption."""
        if caption:
            self._parts.append(f"**{caption}**\n")
        self._parts.append(md_table(headers, rows, floatfmt=floatfmt, align=align))

    def matrix(self, M, row_labels=None, col_labels=None, floatfmt=".3f", caption: str | None = None,
               corner: str = "") -> None:
        """A labelled matrix (:func:`md_matrix`)."""
        if caption:
            self._parts.append(f"**{caption}**\n")
        self._parts.append(md_matrix(M, row_labels, col_labels, floatfmt=floatfmt, corner=corner))

    def code(self, text: str, lang: str = "") -> None:
        """A fenced code block."""
        self._parts.append(f"```{lang}\n{text.rstrip()}\n```\n")

    def details(self, summary: str, body: str) -> None:
        """A collapsible block (``<details>``) holding markdown ``body``."""
        self._parts.append(f"<details><summary>{summary}</summary>\n\n{body.rstrip()}\n\n</details>\n")

    def figure_path(self, filename: str) -> Path:
        """Where to save a figure called ``filename`` (inside ``out_dir``)."""
        return self.out_dir / filename

    def figure(self, path: str | os.PathLike, caption: str) -> None:
        """Reference a saved figure with a caption.

        ``path`` is absolute (e.g. from :meth:`figure_path`) or relative to ``out_dir``.
        """
        p = Path(path)
        if not p.is_absolute():
            p = self.out_dir / p
        if not p.exists():
            raise FileNotFoundError(f"ReportWriter.figure: {p} was not written")
        self.figures.append(p)
        rel = os.path.relpath(p, self.out_dir).replace(os.sep, "/")
        self._parts.append(f"![{caption}]({rel})\n\n*{caption}*\n")

    # ---- output
    def markdown(self) -> str:
        """The report text so far."""
        return "\n".join(self._parts)

    def write(self, report_name: str = "report.md", data_name: str = "data.json") -> tuple[Path, Path]:
        """Write ``report.md`` and ``data.json`` into ``out_dir``; returns both paths.

        Both texts are built first, then staged in temporary files and renamed together
        (:class:`spinlin._io.AtomicFiles`): if either fails neither file changes.
        """
        md, js = self.out_dir / report_name, self.out_dir / data_name
        texts = {md: self.markdown(), js: dumps_json(self.data)}
        with AtomicFiles() as out:
            for path, text in texts.items():
                out.open(path, "w").write(text)
        return md, js


class OneLineParser(argparse.ArgumentParser):
    """``argparse`` parser whose errors are one line, ``PROG: error: ...`` on stderr, exit status 2
    (the analysis scripts' convention: no usage block)."""

    def error(self, message):  # noqa: D401 - argparse API
        print(f"{self.prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
        raise SystemExit(2)


def add_size_modes(parser, quick_help: str = "default sizes (`make report`)", full_help: str = "paper-size runs") -> None:
    """Add the mutually exclusive ``--quick`` (default) / ``--full`` / ``--smoke`` options of the
    analysis scripts to an ``argparse`` parser; read the choice with :func:`size_mode`."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--quick", dest="mode", action="store_const", const="quick", help=quick_help)
    g.add_argument("--full", dest="mode", action="store_const", const="full", help=full_help)
    g.add_argument("--smoke", dest="mode", action="store_const", const="smoke",
                   help="tiny runs for the test-suite (numbers not meaningful)")


def size_mode(args) -> str:
    """The size mode chosen with :func:`add_size_modes` ('quick' when none was given)."""
    return args.mode or "quick"


def study_parser(prog: str, doc: str, default_out, default_seed: int, *, quick_help: str, full_help: str,
                 seed_help: str = "seed of every random draw") -> OneLineParser:
    """The common options of a study script: those of :func:`base_study_parser`, the size modes and ``--seed``.

    Parameters
    ----------
    prog, doc, default_out
        As :func:`base_study_parser`.
    default_seed : int
        Default of ``--seed``.
    quick_help, full_help, seed_help : str
        Help texts.

    Returns
    -------
    OneLineParser
        Add the script's own options, then read them with :func:`parse_study_args`.
    """
    p = base_study_parser(prog, doc, default_out)
    add_size_modes(p, quick_help=quick_help, full_help=full_help)
    p.add_argument("--seed", type=int, default=default_seed, help=f"{seed_help} (default {default_seed})")
    return p


def base_study_parser(prog: str, doc: str, default_out) -> OneLineParser:
    """``--out`` (directory) and ``--debug`` of every study script (:func:`study_parser` adds sizes and seed).

    Parameters
    ----------
    prog, doc : str
        Program name of the error lines; the script's docstring (its first line is the description).
    default_out : path-like
        Default output directory.

    Returns
    -------
    OneLineParser
    """
    p = OneLineParser(prog=prog, description=doc.splitlines()[0])
    p.add_argument("--out", default=Path(default_out), type=Path,
                   help=f"output directory for report.md, data.json and figures (default {default_out})")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    return p


def parse_study_args(p: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    """Parse with a :func:`study_parser`; ``mode`` set, ``--seed >= 0`` and ``--out`` not a file checked
    (one error line and exit status 2 otherwise)."""
    args = p.parse_args(argv)
    args.mode = size_mode(args)
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.out.exists() and not args.out.is_dir():
        p.error(f"--out {args.out} exists and is not a directory")
    return args



def run_study(prog: str, argv, parse: Callable[[Any], argparse.Namespace],
              work: Callable[[argparse.Namespace], tuple["ReportWriter", str | None]], *,
              interrupted: str = "interrupted") -> int:
    """The ``main()`` of a study script: parse the options, run, and turn bad input into one error line.

    Parameters
    ----------
    prog : str
        Program name of the error line (``"PROG: error: ..."``).
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).
    parse : callable
        ``parse(argv) -> args``; an ``argparse`` exit (``--help``, a bad option: one line from
        :class:`OneLineParser`) is returned as its exit status.
    work : callable
        ``work(args) -> (report_writer, detail)``: computes and writes the report; ``detail`` (e.g. the run times)
        is printed in parentheses after the written files, unless ``args.quiet``.
    interrupted : str
        Printed on stderr on Ctrl-C (exit status 130), e.g. where a resumable run can be continued.

    Returns
    -------
    int
        0; 2 after one line ``PROG: error: ...`` on stderr for a ``ValueError`` (every :class:`~spinlin.errors.
        SpinlinError`) or ``OSError`` (with ``args.debug`` the traceback instead); 130 when interrupted.
    """
    try:
        args = parse(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2
    try:
        rw, detail = work(args)
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:  # SpinlinError subclasses ValueError
        if getattr(args, "debug", False):
            raise
        print(f"{prog}: error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return 2
    if not getattr(args, "quiet", False):
        print(f"wrote {rw.out_dir / 'report.md'}, {rw.out_dir / 'data.json'} and {len(rw.figures)} figures"
              + (f" ({detail})" if detail else ""))
    return 0
