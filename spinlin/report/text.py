"""Plain-text tables for a terminal (the ``spinlin`` command's output).

The markdown helpers of :mod:`spinlin.report.tables` write reports; a terminal needs columns
aligned with spaces instead.  Cells are formatted with :func:`spinlin.report.tables.fmt_num`
(strings pass through), so numbers read the same in both.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .tables import fmt_num

__all__ = ["text_table", "display_clean"]


def _is_number(s: str) -> bool:
    """A cell that reads as a number (real, ``a ± bi`` of ``fmt_complex``, a percentage) or is empty."""
    if s in ("", "-", "inf", "-inf", "nan"):
        return True
    try:
        float(s.rstrip("%"))
        return True
    except ValueError:
        pass
    try:
        complex(s.replace(" ", "").replace("i", "j"))
        return True
    except ValueError:
        return False


def text_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], indent: str = "",
               floatfmt: str = ".5g") -> str:
    """Aligned plain-text table: numeric columns right-aligned, text left-aligned.

    Parameters
    ----------
    headers : sequence of str
        Column headers (with units in brackets).
    rows : sequence of sequence
        Cells: strings as they are, anything else through :func:`~spinlin.report.tables.fmt_num`
        with ``floatfmt``.
    indent : str
        Prefix of every line.
    floatfmt : str
        Format of non-string cells.

    Returns
    -------
    str
        Header line, a line of dashes, one line per row (no trailing newline or spaces).

    Examples
    --------
    >>> print(text_table(["name", "x [m]"], [["a", 1.5], ["bb", "-12"]]))
    name  x [m]
    ----  -----
    a       1.5
    bb      -12
    """
    cells = [[c if isinstance(c, str) else fmt_num(c, floatfmt) for c in r] for r in rows]
    ncol = len(headers)
    width = [max([len(headers[j])] + [len(r[j]) for r in cells]) for j in range(ncol)]
    numeric = [bool(cells) and all(_is_number(r[j]) for r in cells) for j in range(ncol)]

    def line(items):
        out = [(s.rjust(width[j]) if numeric[j] else s.ljust(width[j])) for j, s in enumerate(items)]
        return (indent + "  ".join(out)).rstrip()

    lines = [line(headers), indent + "  ".join("-" * w for w in width)]
    lines += [line(r) for r in cells]
    return "\n".join(lines)


def display_clean(values, rel: float = 1e-12) -> np.ndarray:
    """Copy of ``values`` (real or complex) with parts below ``rel`` times the largest magnitude set to 0.

    For display only: removes round-off such as ``-1.5e-15`` next to entries of order 1.

    Parameters
    ----------
    values : array_like
    rel : float
        Relative threshold [-].

    Returns
    -------
    ndarray
    """
    a = np.array(values, dtype=complex if np.iscomplexobj(values) else float)
    if a.size == 0:
        return a
    tol = rel * float(np.max(np.abs(a)))
    if np.iscomplexobj(a):
        re, im = a.real.copy(), a.imag.copy()
        re[np.abs(re) <= tol] = 0.0
        im[np.abs(im) <= tol] = 0.0
        return re + 1j * im
    a[np.abs(a) <= tol] = 0.0
    return a
