"""Sweep records: lossless JSON encoding, per-point seeds, fingerprints, crash-safe storage, the table.

The storage side of :mod:`spinlin.studies.sweep` (the runner):

- :func:`encode` / :func:`decode` -- plain JSON with floats written by ``repr`` (shortest string
  that round-trips exactly) and non-finite floats / complex numbers encoded explicitly;
- :func:`point_seed` / :func:`point_rng` -- the generator of point ``i`` of a sweep,
  ``default_rng(SeedSequence(seed, spawn_key=(i,)))``;
- the sweep fingerprint (:func:`fingerprint`) and the per-record checksum
  (:func:`record_checksum`), the strict validation of a manifest, of the records already on
  disk (for ``resume``) and of a table (:func:`load_results`);
- atomic writes (temporary file, ``fsync``, ``os.replace``) and the advisory directory lock;
- :class:`SweepResult` and :func:`load_results` -- the table ``OUT/results.json``.

Format ``spinlin-sweep/2``.  The manifest holds the sweep name, seed, point count, SHA-256 of
the point list, point function, spinlin version, the caller's ``inputs`` (provenance: study,
vehicle and its content hash, grid, ...) and ``sweep``, the fingerprint: SHA-256 of the canonical
JSON (sorted keys, compact) of every manifest field but ``name`` and ``sweep``.  A record is
``{"index", "point", "status", "result", "error", "sweep", "sha256"}``: ``sweep`` is the
fingerprint of the sweep that wrote it and ``sha256`` the SHA-256 of the canonical JSON of the
record without ``sha256``.  A record is trusted only if it parses as strict JSON (no ``NaN`` /
``Infinity`` literals), has exactly these keys with the right types (``ok``: ``result`` a dict
and ``error`` null; ``failed``: ``result`` null and ``error`` ``{"type", "message",
"traceback"}`` strings), its point is the sweep's point of that index, its fingerprint is the
sweep's and its checksum matches.  The checksum detects accidental or hand edits, not a
deliberate forgery (anyone can recompute it).  Directories of format ``spinlin-sweep/1`` (no
fingerprints, no checksums) are refused.

Imports nothing of spinlin but the standard-library base module ``spinlin._io``, so worker processes load
it quickly.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .._io import _fsync_dir

if TYPE_CHECKING:  # pragma: no cover
    from .sweep import Sweep

__all__ = ["FORMAT", "encode", "decode", "point_seed", "point_rng", "fingerprint", "record_checksum",
           "SweepMismatchError", "SweepResult", "load_results"]

#: Format tag of manifests and tables.
FORMAT = "spinlin-sweep/2"
#: Older formats, refused with a clear message.
_OLD_FORMATS = ("spinlin-sweep/1",)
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


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _decode_hook(d: dict) -> Any:
    if "__float__" not in d and "__complex__" not in d:
        return d
    if len(d) == 1 and d.get("__float__") in ("nan", "inf", "-inf"):
        return float(d["__float__"])
    z = d.get("__complex__")
    if len(d) == 1 and isinstance(z, list) and len(z) == 2 and all(_is_number(x) for x in z):
        return complex(z[0], z[1])
    raise ValueError(f"malformed encoded value {_short(d)}")


def decode(obj: Any) -> Any:
    """Inverse of :func:`encode` on parsed JSON (``nan``/``inf``/complex restored).

    Raises
    ------
    ValueError
        For a malformed encoded value (e.g. ``{"__float__": "abc"}``).
    """
    if isinstance(obj, dict):
        return _decode_hook({k: decode(v) for k, v in obj.items()})
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def _dumps(obj: Any) -> str:
    """Compact canonical JSON text of already-encoded data (no NaN literals)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def _canonical(obj: Any) -> str:
    """Canonical JSON text (sorted keys, compact, ASCII) of already-encoded data: what is hashed."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _reject_constant(name: str) -> Any:
    raise ValueError(f"the non-standard JSON literal {name} is not allowed")


def _strict_loads(text: str) -> Any:
    """Parse strict JSON: ``NaN`` / ``Infinity`` literals are refused (``ValueError``)."""
    return json.loads(text, parse_constant=_reject_constant)


def _short(value: Any, n: int = 60) -> str:
    """``repr`` of ``value`` cut to ``n`` characters (for one-line messages)."""
    txt = repr(value)
    return txt if len(txt) <= n else txt[:n - 3] + "..."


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


# ---------------------------------------------------------------------------- fingerprints
#: Manifest fields that are not part of the fingerprint (a label, and the fingerprint itself).
_UNHASHED = ("name", "sweep")


def fingerprint(manifest: Mapping[str, Any]) -> str:
    """Fingerprint of a sweep: SHA-256 of the canonical JSON of its manifest without ``name`` / ``sweep``.

    Two sweeps with the same fingerprint have the same format, seed, points, point function,
    spinlin version and ``inputs``, hence the same records.
    """
    return _sha256(_canonical({k: v for k, v in manifest.items() if k not in _UNHASHED}))


def record_checksum(record: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of an (encoded) record without its ``sha256`` field."""
    return _sha256(_canonical({k: v for k, v in record.items() if k != "sha256"}))


def _record_text(index: int, point_enc: Any, status: str, result: Any, error: Any, sweep_fp: str) -> str:
    """JSON text of a record, with its fingerprint and checksum."""
    rec = {"index": index, "point": point_enc, "status": status, "result": result, "error": error,
           "sweep": sweep_fp}
    rec["sha256"] = record_checksum(rec)
    return _dumps(rec)


class SweepMismatchError(ValueError):
    """A stored manifest (or a table's) does not match the sweep being resumed.

    Attributes
    ----------
    path : str
        The manifest (or table) that was read.
    diffs : list of (str, object, object)
        ``(field, stored, this sweep)`` of every differing field; ``inputs`` fields are named
        ``inputs.<key>``.
    """

    def __init__(self, path: str, diffs: list, notes: Mapping[str, str] | None = None):
        self.path, self.diffs = path, list(diffs)
        notes = dict(notes or {})
        parts = [f"{f} {_show(a)} (stored) != {_show(b)} (this sweep)" + (f" [{notes[f]}]" if f in notes else "")
                 for f, a, b in self.diffs]
        super().__init__(f"cannot resume: {path!r} does not match this sweep: " + "; ".join(parts)
                         + " -- use a new output directory or the original inputs")

    @property
    def fields(self) -> list[str]:
        """Names of the differing fields."""
        return [f for f, _, _ in self.diffs]

    def with_notes(self, notes: Mapping[str, str]) -> SweepMismatchError:
        """The same error with ``[note]`` after the named fields (e.g. what an input change means)."""
        return SweepMismatchError(self.path, self.diffs, notes)


# ---------------------------------------------------------------------------- storage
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


def _read_text(path: Path, what: str) -> str:
    """Text of ``path`` (UTF-8); a ``ValueError`` naming the file if it is not UTF-8."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {str(path)!r} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
                         "delete it to recompute") from None


def _parse(text: str, path: Path, what: str) -> Any:
    try:
        return _strict_loads(text)
    except ValueError as exc:  # json.JSONDecodeError or a NaN / Infinity literal
        raise ValueError(f"{what} {str(path)!r} is not valid JSON ({exc}); delete it to recompute") from None


def _read_json(path: Path, what: str) -> Any:
    """Strict JSON of ``path`` (not decoded: ``nan`` / complex stay in their encoded form)."""
    return _parse(_read_text(path, what), path, what)


def _check_format(found: Any, path: Path, what: str) -> None:
    if not isinstance(found, dict):
        raise ValueError(f"{str(path)!r} is not a sweep {what}")
    fmt = found.get("format")
    if fmt in _OLD_FORMATS:
        raise ValueError(f"{str(path)!r} was written by an older spinlin ({fmt}, without fingerprints and "
                         f"checksums; this version writes {FORMAT}): use a new output directory, or delete the "
                         "directory to recompute")
    if fmt != FORMAT:
        raise ValueError(f"{str(path)!r} is not a {FORMAT} {what} (format {_short(fmt)})")


def _show(value: Any) -> str:
    """Short repr for a mismatch message (SHA-256 hex digests cut to 12 digits)."""
    if isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value):
        return repr(value[:12] + "...")
    return _short(value)


def _check_manifest(found: Any, expected: dict, path: Path) -> None:
    """Refuse a stored manifest that differs from ``expected`` (:class:`SweepMismatchError`).

    The differing ``inputs`` keys come first (they say what the user changed), then the other
    fields; the fingerprint ``sweep`` is named only if nothing else differs (a hand-edited manifest).
    """
    _check_format(found, path, "manifest")
    diffs = []
    old, new = found.get("inputs"), expected.get("inputs", {})
    if isinstance(old, dict):
        diffs += [(f"inputs.{key}", old.get(key), new.get(key)) for key in sorted(set(old) | set(new))
                  if old.get(key) != new.get(key)]
    diffs += [(k, found.get(k), v) for k, v in expected.items()
              if k != "sweep" and not (k == "inputs" and isinstance(old, dict)) and found.get(k) != v]
    if not diffs and (found.get("sweep") != expected.get("sweep") or fingerprint(found) != found.get("sweep")):
        diffs.append(("sweep", found.get("sweep"), expected.get("sweep")))  # the manifest was edited by hand
    if diffs:
        raise SweepMismatchError(str(path), diffs)


def _table_manifest(path: Path) -> Any:
    """The manifest in the first line of a table (without reading its records)."""
    with open(path, "rb") as fh:
        line = fh.readline(1 << 24)
    tail = b',"records":[\n'
    try:
        head = _strict_loads(line[:-len(tail)].decode("utf-8") + "}") if line.endswith(tail) else None
    except ValueError:
        head = None
    if not isinstance(head, dict):
        raise ValueError(f"table {str(path)!r} is not a {FORMAT} table; delete it to recompute")
    _check_format(head, path, "table")
    return head.get("manifest")


class _ForeignRecord(Exception):
    """A well-formed record of another sweep (another fingerprint)."""


def _validate_record(rec: Any, index: int, point_enc: Any, sweep_fp: str) -> str:
    """Status of a parsed record, or ``ValueError`` naming the broken rule (``_ForeignRecord``)."""
    if not isinstance(rec, dict) or set(rec) != _RECORD_KEYS:
        keys = sorted(rec) if isinstance(rec, dict) else type(rec).__name__
        raise ValueError(f"is not a {FORMAT} record (keys {_short(keys, 120)}, expected {sorted(_RECORD_KEYS)})")
    if rec["sha256"] != record_checksum(rec):
        raise ValueError("fails its checksum (it was edited after it was written)")
    if rec["sweep"] != sweep_fp:
        raise _ForeignRecord()
    if type(rec["index"]) is not int or rec["index"] != index or _dumps(rec["point"]) != _dumps(point_enc):
        raise ValueError(f"does not match point {index} of this sweep")
    status, result, error = rec["status"], rec["result"], rec["error"]
    if status == "ok":
        if not isinstance(result, dict) or error is not None:
            raise ValueError("has status 'ok' but no result dict (or an error)")
    elif status == "failed":
        if (result is not None or not isinstance(error, dict) or set(error) != _ERROR_KEYS
                or not all(isinstance(error[k], str) for k in _ERROR_KEYS)):
            raise ValueError(f"has status 'failed' without an error {{{', '.join(sorted(_ERROR_KEYS))}}} of "
                             "strings (or with a result)")
    else:
        raise ValueError(f"has status {_short(status)} (expected 'ok' or 'failed')")
    try:
        decode(result)
    except ValueError as exc:
        raise ValueError(f"holds a {exc}") from None
    return status


_RECORD_KEYS = frozenset(("index", "point", "status", "result", "error", "sweep", "sha256"))
_ERROR_KEYS = frozenset(("type", "message", "traceback"))


def _existing_records(points_dir: Path, sweep: Sweep, sweep_fp: str) -> dict[int, tuple[str, str]]:
    """Validated ``(record text, status)`` already on disk, by index; then stale temporary files removed.

    Raises
    ------
    ValueError
        Naming the first (by name) record that is not valid JSON, not UTF-8, breaks the record
        schema or fails its checksum; or counting the records of another sweep.
    """
    found: dict[int, tuple[str, str]] = {}
    foreign: list[str] = []
    stale: list[str] = []
    n = len(sweep.points)
    for entry in sorted(os.scandir(points_dir), key=lambda e: e.name):
        if entry.name.startswith(_TMP_PREFIX):
            stale.append(entry.path)
            continue
        m = _RECORD_RE.match(entry.name)
        if not m:
            continue
        index = int(m.group(1))
        path = Path(entry.path)
        if index >= n or entry.name != _record_name(index):
            raise ValueError(f"record {str(path)!r} does not belong to this sweep of {n} points; "
                             "delete it to recompute")
        text = _read_text(path, "record").strip()
        try:
            status = _validate_record(_parse(text, path, "record"), index, sweep._encoded[index], sweep_fp)
        except _ForeignRecord:
            foreign.append(str(path))
            continue
        except ValueError as exc:
            msg = str(exc)
            if not msg.startswith("record "):
                msg = f"record {str(path)!r} {msg}; delete it to recompute"
            raise ValueError(msg) from None
        found[index] = (text, status)
    if foreign:
        raise ValueError(f"{len(foreign)} record(s) in {str(points_dir)!r} (first {Path(foreign[0]).name}) were "
                         "written by another sweep (another seed, points, point function, spinlin version or "
                         "inputs; its manifest was deleted or replaced): delete them, or the directory, to "
                         "recompute, or use a new output directory")
    for path in stale:  # only once the directory is known to be this sweep's: a refusal changes nothing
        with contextlib.suppress(OSError):
            os.unlink(path)
    return found


def _has_records(points_dir: Path) -> bool:
    if not points_dir.is_dir():
        return False
    return any(_RECORD_RE.match(e.name) for e in os.scandir(points_dir))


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
        ``traceback``), ``sweep`` (fingerprint) and ``sha256`` (checksum); decoded
        (``nan``/``inf`` as floats).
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

        Raises
        ------
        ValueError
            For an unknown ``source``, or a value that is not a real number (e.g. a list).
        """
        if source not in ("result", "point"):
            raise ValueError(f"source = {source!r} must be 'result' or 'point'")
        out = np.full(len(self.records), np.nan)
        for i, r in enumerate(self.records):
            d = r.get(source) or {}
            if key in d and d[key] is not None:
                v = d[key]
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f"column {key!r}: {source} of record {i} is {_short(v)}, not a real number")
                out[i] = float(v)
        return out


def load_results(out_dir: str | os.PathLike) -> SweepResult:
    """Read and verify ``OUT/results.json`` of a finished sweep.

    The table must be strict JSON of format :data:`FORMAT`; its manifest must carry its own
    fingerprint and every record must pass the record rules (schema, index, fingerprint of
    the table's manifest, checksum; see the module docstring).

    Raises
    ------
    OSError
        If the table does not exist (the sweep did not finish: resume it).
    ValueError
        If it is not a valid sweep table (the message names the file and, for a record, its index).
    """
    out = Path(out_dir)
    path = out / TABLE
    obj = _read_json(path, "table")
    _check_format(obj, path, "table")
    manifest, records = obj.get("manifest"), obj.get("records")
    if (not isinstance(manifest, dict) or not isinstance(records, list)
            or fingerprint(manifest) != manifest.get("sweep") or obj.get("n_points") != len(records)
            or manifest.get("n_points") != len(records)):
        raise ValueError(f"table {str(path)!r} has an inconsistent manifest or point count; delete it and resume "
                         "the sweep to rebuild it")
    n_failed = 0
    for i, rec in enumerate(records):
        try:
            point = rec.get("point") if isinstance(rec, dict) else None
            n_failed += _validate_record(rec, i, point, manifest["sweep"]) != "ok"
        except _ForeignRecord:
            raise ValueError(f"table {str(path)!r}: record {i} was written by another sweep") from None
        except ValueError as exc:
            raise ValueError(f"table {str(path)!r}: record {i} {exc}") from None
    if obj.get("n_failed") != n_failed:
        raise ValueError(f"table {str(path)!r}: n_failed = {_short(obj.get('n_failed'))} but {n_failed} records failed")
    return SweepResult(out, path, manifest, [decode(r) for r in records])


def _table_text(manifest: dict, texts: list[str], n_failed: int) -> str:
    head = _dumps({"format": FORMAT, "manifest": manifest, "n_points": len(texts), "n_failed": n_failed})
    return head[:-1] + ',"records":[\n' + ",\n".join(texts) + "\n]}\n"
