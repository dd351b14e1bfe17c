"""Sweep records: lossless JSON encoding, per-point seeds, crash-safe storage and the results table.

The storage side of :mod:`spinlin.studies.sweep` (the runner):

- :func:`encode` / :func:`decode` -- plain JSON with floats written by ``repr`` (shortest string
  that round-trips exactly) and non-finite floats / complex numbers encoded explicitly;
- :func:`point_seed` / :func:`point_rng` -- the generator of point ``i`` of a sweep,
  ``default_rng(SeedSequence(seed, spawn_key=(i,)))``;
- atomic writes (temporary file, ``fsync``, ``os.replace``), the advisory directory lock and the
  validation of a manifest and of the records already on disk (for ``resume``);
- :class:`SweepResult` and :func:`load_results` -- the table ``OUT/results.json``.

Imports nothing of spinlin, so worker processes load it quickly.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .sweep import Sweep

__all__ = ["FORMAT", "encode", "decode", "point_seed", "point_rng", "SweepResult", "load_results"]

#: Format tag of manifests and tables.
FORMAT = "spinlin-sweep/1"
MANIFEST = "manifest.json"
TABLE = "results.json"
POINTS_DIR = "points"
_TMP_PREFIX = ".tmp-"
_RECORD_RE = re.compile(r"^(\d+)\.json$")


# ---------------------------------------------------------------------------- encoding
_RESERVED = ("__float__", "__complex__")


def encode(obj: Any, where: str = "value") -> Any:
    """Convert ``obj`` to plain JSON types, losslessly.

    Finite floats stay floats (``json`` writes them with ``repr``, which round-trips
    exactly); ``nan``, ``inf`` and ``-inf`` become ``{"__float__": "nan"}`` etc.; complex
    numbers ``{"__complex__": [re, im]}``; numpy scalars and arrays Python numbers and
    (nested) lists; tuples lists.

    Parameters
    ----------
    obj : object
        ``None``, bool, int, float, complex, str, numpy scalars / arrays, and lists,
        tuples and dicts (with ``str`` keys) of these.
    where : str
        Name used in the error message.

    Raises
    ------
    TypeError
        For any other type, a non-``str`` key or a reserved key (``__float__``, ``__complex__``).
    """
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        return {"__float__": "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}
    if isinstance(obj, (complex, np.complexfloating)):
        z = complex(obj)
        return {"__complex__": [encode(z.real), encode(z.imag)]}
    if isinstance(obj, np.ndarray):
        return encode(obj.tolist(), where)
    if isinstance(obj, (list, tuple)):
        return [encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: key {k!r} is not a str")
            if k in _RESERVED:
                raise TypeError(f"{where}: key {k!r} is reserved for the encoding")
            out[k] = encode(v, f"{where}[{k!r}]")
        return out
    raise TypeError(f"{where}: {type(obj).__name__} is not JSON-serialisable")


def _decode_hook(d: dict) -> Any:
    if len(d) == 1:
        if "__float__" in d:
            return float(d["__float__"])
        if "__complex__" in d:
            re_, im = d["__complex__"]
            return complex(re_, im)
    return d


def decode(obj: Any) -> Any:
    """Inverse of :func:`encode` on parsed JSON (``nan``/``inf``/complex restored)."""
    if isinstance(obj, dict):
        return _decode_hook({k: decode(v) for k, v in obj.items()})
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def _dumps(obj: Any) -> str:
    """Compact canonical JSON text of already-encoded data (no NaN literals)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def _loads(text: str) -> Any:
    return json.loads(text, object_hook=_decode_hook)


# ---------------------------------------------------------------------------- seeds
def _check_seed(seed: Any) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"sweep seed = {seed!r} must be an integer >= 0")
    return int(seed)


def point_seed(seed: int, index: int) -> np.random.SeedSequence:
    """Seed sequence of point ``index`` of a sweep with seed ``seed``.

    ``SeedSequence(seed, spawn_key=(index,))``, identical to ``SeedSequence(seed).spawn(n)[index]``:
    statistically independent streams for different indices.
    """
    return np.random.SeedSequence(_check_seed(seed), spawn_key=(int(index),))


def point_rng(seed: int, index: int) -> np.random.Generator:
    """Generator of point ``index``: ``default_rng(point_seed(seed, index))``."""
    return np.random.default_rng(point_seed(seed, index))


# ---------------------------------------------------------------------------- storage
def _fsync_dir(path: Path) -> None:
    if os.name != "posix":  # pragma: no cover
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some filesystems refuse
        pass
    finally:
        os.close(fd)


def _atomic_write(path: Path, text: str, sync_dir: bool = False) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same dir, fsync, ``os.replace``)."""
    fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX + path.name + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if sync_dir:
        _fsync_dir(path.parent)


def _record_name(index: int) -> str:
    return f"{index:06d}.json"


@contextlib.contextmanager
def _lock(out: Path):
    """Advisory exclusive lock on ``out/.lock`` (POSIX; released by the OS if the process dies)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    with open(out / ".lock", "a") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OSError(f"sweep directory {str(out)!r} is in use by another run") from None
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _read_json(path: Path, what: str) -> Any:
    try:
        return _loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {str(path)!r} is not valid JSON ({exc}); delete it to recompute") from None


def _check_manifest(found: Any, expected: dict, path: Path) -> None:
    if not isinstance(found, dict):
        raise ValueError(f"{str(path)!r} is not a sweep manifest")
    diffs = [f"{k} {found.get(k)!r} (stored) != {v!r} (this sweep)"
             for k, v in expected.items() if found.get(k) != v]
    if diffs:
        raise ValueError(f"cannot resume: {str(path)!r} does not match this sweep: " + "; ".join(diffs)
                         + " -- use a new output directory or the original sweep")


def _existing_records(points_dir: Path, sweep: Sweep) -> dict[int, tuple[str, str]]:
    """Validated ``(record text, status)`` already on disk, by index; stale temporary files removed."""
    found: dict[int, tuple[str, str]] = {}
    n = len(sweep.points)
    for entry in os.scandir(points_dir):
        if entry.name.startswith(_TMP_PREFIX):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
            continue
        m = _RECORD_RE.match(entry.name)
        if not m:
            continue
        index = int(m.group(1))
        path = Path(entry.path)
        if index >= n or entry.name != _record_name(index):
            raise ValueError(f"record {str(path)!r} does not belong to this sweep of {n} points")
        text = path.read_text(encoding="utf-8").strip()
        try:
            rec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"record {str(path)!r} is not valid JSON ({exc}); delete it to recompute") from None
        if (not isinstance(rec, dict) or rec.get("index") != index
                or _dumps(rec.get("point")) != _dumps(sweep._encoded[index])
                or rec.get("status") not in ("ok", "failed")):
            raise ValueError(f"record {str(path)!r} does not match point {index} of this sweep")
        found[index] = (text, rec["status"])
    return found


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of :func:`run_sweep` (or :func:`load_results`).

    Attributes
    ----------
    out_dir : Path
    table_path : Path
        ``OUT/results.json``.
    manifest : dict
    records : list of dict
        In index order: ``index``, ``point``, ``status`` (``'ok'`` / ``'failed'``),
        ``result`` (dict or ``None``), ``error`` (``None`` or dict with ``type``, ``message``,
        ``traceback``); decoded (``nan``/``inf`` as floats).
    n_computed, n_resumed : int
        Points evaluated by this call / found on disk.
    seconds : float
        Wall time of this call [s].
    """

    out_dir: Path
    table_path: Path
    manifest: dict
    records: list
    n_computed: int = 0
    n_resumed: int = 0
    seconds: float = 0.0

    @property
    def n_points(self) -> int:
        return len(self.records)

    @property
    def failed(self) -> list[dict]:
        """Records of the failed points."""
        return [r for r in self.records if r["status"] != "ok"]

    @property
    def n_failed(self) -> int:
        return len(self.failed)

    def column(self, key: str, source: str = "result") -> np.ndarray:
        """Float array of ``record[source][key]`` over the points (NaN where failed or missing).

        Parameters
        ----------
        key : str
            Result (or point parameter) name.
        source : {'result', 'point'}
        """
        if source not in ("result", "point"):
            raise ValueError(f"source = {source!r} must be 'result' or 'point'")
        out = np.full(len(self.records), np.nan)
        for i, r in enumerate(self.records):
            d = r.get(source) or {}
            if key in d and d[key] is not None:
                out[i] = float(d[key])
        return out


def load_results(out_dir: str | os.PathLike) -> SweepResult:
    """Read ``OUT/results.json`` of a finished sweep.

    Raises
    ------
    OSError
        If the table does not exist (the sweep did not finish: resume it).
    ValueError
        If it is not a sweep table.
    """
    out = Path(out_dir)
    obj = _read_json(out / TABLE, "table")
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise ValueError(f"{str(out / TABLE)!r} is not a {FORMAT} table")
    return SweepResult(out, out / TABLE, obj["manifest"], obj["records"])


def _table_text(manifest: dict, texts: list[str], n_failed: int) -> str:
    head = _dumps({"format": FORMAT, "manifest": manifest, "n_points": len(texts), "n_failed": n_failed})
    return head[:-1] + ',"records":[\n' + ",\n".join(texts) + "\n]}\n"
