"""HDF5 results files: scene, seed, provenance and realizations, streamed as produced.

This module is the only user of h5py in polyfem.  The layout is documented in
``docs/results.md``; in short::

    /                         attrs: format, format_version, scene_text, scene_hash,
                                     seed, provenance, created_utc, sweep, n_points, resumes
    /summary/                 optional run-level summary (attr "json" + array datasets)
    /points/<k>/              attrs: index, parameters (JSON), seed_spawn_key, timing (JSON)
    /points/<k>/realizations/<index:06d>/
                              one dataset per observable; attrs: index, complete, used, ...
    /points/<k>/summary/      optional per-point summary

A non-sweep run has exactly one point, ``/points/0``.

Crash safety
------------
A realization is written as datasets first; the attribute ``complete=True``
is set last and the file is flushed.  Readers and resumed runs
(:meth:`Point.completed_indices`) count only complete groups, and
:meth:`Point.discard_incomplete` deletes the others, so a run interrupted
while writing (an exception, Ctrl-C) never leaves a half realization that a
resume would count.  HDF5 itself is not journaled: a process killed by the
operating system in the middle of an HDF5 metadata write can, rarely, leave a
file that h5py cannot open at all.  Flushing after each realization keeps that
window short; a run that must survive hard kills should write each session to
a new file.

Only one process may have a results file open for writing (HDF5 file
locking enforces this); parallel ensembles send results to the parent
process, which alone writes.  A reader that finds the file locked by a writer
opens it without the lock (:attr:`Store.being_written`) and sees the state of
the writer's last flush (:func:`read_verified` retries a check that fails
mid-write).

Integrity
---------
Every array is written with the Fletcher-32 filter, 0-d values in the compact
layout (inside their checksummed object header), and every text attribute
with a SHA-256 digest (``<name>_sha256``, as h5py keeps text in HDF5's global
heap, which has no checksum).  :meth:`Store.verify` checks the structure and
every checksum; :meth:`Store.open` verifies a file read-only before opening it
for writing, so that a damaged file is never modified.  See docs/results.md.
"""
from __future__ import annotations

import datetime as _dt
import errno
import hashlib
import json
import os
import re
import time
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import Iterator, Mapping

import h5py
import numpy as np

from polyfem.errors import FileError, ParameterError, check_choice, check_integer
from polyfem.estimate import Estimate
from polyfem.jsontree import plain
from polyfem.seeding import check_seed, point_seed

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MAX_REALIZATION_INDEX",
    "sha256_hex",
    "Store",
    "Point",
    "StoredRealization",
    "read_verified",
]

#: Value of the root attribute ``format``.
FORMAT = "polyfem-results"
#: Version of the layout described in docs/results.md.
FORMAT_VERSION = 2
#: Realization groups are named ``f"{index:06d}"``; indices stay below 10**6
#: so that names sort numerically.
MAX_REALIZATION_INDEX = 999_999

_COMPRESSIONS = ("gzip", "lzf", None)
_GZIP_LEVEL = 4
#: arrays smaller than this are not compressed (filters cost more than they
#: save on a few hundred bytes); every array is checksummed whatever its size
_COMPRESS_MIN_BYTES = 4096
#: target chunk size, bytes
_CHUNK_BYTES = 1 << 20
#: attributes managed by the store on realization groups
_RESERVED_ATTRS = frozenset({"index", "complete", "used"})
_HEX64 = re.compile(r"[0-9a-f]{64}")
#: HDF5 (1.8+) dense attribute storage lifts the 64 KiB attribute limit
_LIBVER = ("v108", "latest")


def sha256_hex(canonical) -> str:
    """SHA-256 hex digest of a canonical serialization (str, UTF-8 encoded, or bytes).

    >>> sha256_hex("abc")
    'ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad'
    """
    if isinstance(canonical, str):
        canonical = canonical.encode("utf-8")
    if not isinstance(canonical, (bytes, bytearray)):
        raise ParameterError(f"canonical must be str or bytes; got {type(canonical).__name__}")
    return hashlib.sha256(canonical).hexdigest()


# ---------------------------------------------------------------------------
# JSON helpers
# ---------------------------------------------------------------------------
def _dumps(obj, name: str, sort_keys: bool = False) -> str:
    try:
        return json.dumps(plain(obj, arrays=True), sort_keys=sort_keys)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be JSON-serializable; {exc}") from None


def _loads(text):
    if isinstance(text, bytes):
        text = text.decode("utf-8")
    return json.loads(text)


def _utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat()


# ---------------------------------------------------------------------------
# datasets
# ---------------------------------------------------------------------------
def check_name(name, what: str, error=ParameterError) -> str:
    """A dataset or attribute name: a non-empty string without '/' (raises ``error``)."""
    if not isinstance(name, str) or name in ("", ".", "..") or "/" in name:
        raise error(
            f"{what} must be a non-empty string without '/' (not '.' or '..'); got {name!r}")
    return name


def numeric_array(value, what: str, error=ParameterError) -> np.ndarray:
    """``value`` as a numeric array (bool, int, float, complex; raises ``error``)."""
    a = np.asarray(value)
    if a.dtype.kind not in "biufc":
        raise error(
            f"{what} must be a number or a numeric (bool, int, float, complex) array; "
            f"got dtype {a.dtype}")
    return a


def _chunk_shape(shape: tuple, itemsize: int):
    """Chunks of about 1 MiB, cut along the first axis only."""
    row = itemsize * int(np.prod(shape[1:], dtype=np.int64)) if len(shape) > 1 else itemsize
    if row > _CHUNK_BYTES:
        return True  # rows larger than a chunk: let h5py choose
    rows = max(1, min(shape[0], _CHUNK_BYTES // max(row, 1)))
    return (rows,) + tuple(shape[1:])


class _Filters:
    """How datasets are written.

    Every dataset carries a checksum that HDF5 verifies on each read: arrays
    are chunked with the Fletcher-32 filter (a damaged chunk raises instead of
    being read as numbers); 0-d values, which HDF5 cannot chunk, use the
    compact layout, i.e. they live inside their object header, which the
    file format (1.8+, ``libver`` v108) protects with its own checksum.
    """

    def __init__(self, compression):
        self.compression = check_choice("compression", compression, _COMPRESSIONS)

    def create(self, group, name: str, a: np.ndarray):
        if a.ndim == 0:
            return _create_compact(group, name, a)
        if a.size == 0:
            return group.create_dataset(name, data=a)  # no raw data to protect
        kwargs = {"chunks": _chunk_shape(a.shape, a.dtype.itemsize), "fletcher32": True}
        if a.nbytes >= _COMPRESS_MIN_BYTES and self.compression:
            kwargs.update(compression=self.compression, shuffle=True)
            if self.compression == "gzip":
                kwargs["compression_opts"] = _GZIP_LEVEL
        return group.create_dataset(name, data=a, **kwargs)


def _create_compact(group, name: str, a: np.ndarray):
    """A dataset of the compact layout (h5py's high-level API cannot ask for it)."""
    a = np.array(a, order="C")
    tid = h5py.h5t.py_create(a.dtype, logical=1)
    sid = h5py.h5s.create(h5py.h5s.SCALAR) if a.ndim == 0 else h5py.h5s.create_simple(a.shape)
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_layout(h5py.h5d.COMPACT)
    dsid = h5py.h5d.create(group.id, name.encode("utf-8"), tid, sid, dcpl=dcpl)
    dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, a)
    return h5py.Dataset(dsid)


#: suffix of the attribute holding the SHA-256 of a text attribute
_DIGEST = "_sha256"


def _set_attr(attrs, key: str, value) -> None:
    """Write an attribute; a text one gets a sibling ``<key>_sha256``.

    h5py stores text as variable-length strings in HDF5's global heap, which
    (unlike object headers and Fletcher-32 chunks) carries no checksum; the
    digest, a 64-byte fixed-length string, lives in the object header and is
    covered by its checksum, so :meth:`Store.verify` can check the text.
    """
    attrs[key] = value
    if isinstance(value, str):
        attrs[key + _DIGEST] = np.bytes_(sha256_hex(value))


def _check_texts(attrs) -> None:
    """Raise ValueError naming a text attribute whose digest does not match."""
    names = set(attrs.keys())
    for key in names:
        if key.endswith(_DIGEST):
            base = key[:-len(_DIGEST)]
            if base not in names:
                raise ValueError(f"attribute {base!r} missing (its digest is there)")
            continue
        value = _from_attr(attrs[key])
        if isinstance(value, str):
            digest = attrs.get(key + _DIGEST, None)
            if digest is None:
                raise ValueError(f"text attribute {key!r} has no digest")
            if _from_attr(digest) != sha256_hex(value):
                raise ValueError(f"text attribute {key!r} does not match its SHA-256 digest")


def _read_dataset(ds):
    # 0-d datasets come back as numpy scalars (np.float64 is a float), others as arrays
    return ds[()]


def _attr_value(value, what: str):
    if isinstance(value, (str, bool, np.bool_)):
        return value
    if isinstance(value, Integral):
        v = int(value)
        if not -2**63 <= v < 2**63:
            raise ParameterError(f"{what} must fit in a 64-bit integer; got {v}")
        return np.int64(v)
    if isinstance(value, Real):
        return float(value)
    if isinstance(value, (np.ndarray, list, tuple)):
        a = numeric_array(value, what)
        if a.ndim != 1:
            raise ParameterError(f"{what} must be a scalar, a string or a 1-D numeric array; "
                                 f"got shape {a.shape}")
        return a
    raise ParameterError(
        f"{what} must be a str, bool, int, float or 1-D numeric array; got {type(value).__name__}")


def _from_attr(value):
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return value


# ---------------------------------------------------------------------------
# summaries: a JSON tree with arrays moved to datasets
# ---------------------------------------------------------------------------
def _encode_summary(obj, path: str, arrays: dict):
    where = path or "summary"
    if isinstance(obj, Mapping):
        out = {}
        for key, value in obj.items():
            check_name(key, f"summary key at {where!r}")
            if key.startswith("$"):
                raise ParameterError(
                    f"summary keys must not start with '$'; got {key!r} at {where!r}")
            out[key] = _encode_summary(value, f"{path}/{key}" if path else key, arrays)
        return out
    if isinstance(obj, (list, tuple)):
        return [_encode_summary(v, f"{path}/{i}" if path else str(i), arrays)
                for i, v in enumerate(obj)]
    if isinstance(obj, Estimate):
        return {"$estimate": {"value": float(obj.value),
                              "standard_error": float(obj.standard_error),
                              "effective_samples": obj.effective_samples,
                              "autocorrelation_time": obj.autocorrelation_time}}
    if isinstance(obj, np.ndarray):
        if obj.ndim == 0:
            return _encode_summary(obj[()], path, arrays)
        arrays[path] = numeric_array(obj, f"summary array {where!r}")
        return {"$array": path}
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Integral):
        return int(obj)
    if isinstance(obj, Real):
        return float(obj)
    raise ParameterError(
        f"summary value at {where!r} must be a dict, list, str, number, None, Estimate or "
        f"numpy array; got {type(obj).__name__}")


def _decode_summary(obj, group):
    if isinstance(obj, dict):
        if set(obj) == {"$array"}:
            return _read_dataset(group[obj["$array"]])
        if set(obj) == {"$estimate"}:
            return Estimate(**obj["$estimate"])
        return {k: _decode_summary(v, group) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode_summary(v, group) for v in obj]
    return obj


def _write_summary(parent, summary, filters: _Filters):
    if not isinstance(summary, Mapping):
        raise ParameterError(f"summary must be a dict; got {type(summary).__name__}")
    arrays: dict = {}
    tree = _encode_summary(summary, "", arrays)
    text = _dumps(tree, "summary")
    if "summary" in parent:
        del parent["summary"]
    group = parent.create_group("summary")
    for path, a in arrays.items():
        filters.create(group, path, a)
    _set_attr(group.attrs, "json", text)


def _read_summary(parent):
    if "summary" not in parent:
        return None
    group = parent["summary"]
    return _decode_summary(_loads(group.attrs["json"]), group)


# ---------------------------------------------------------------------------
# public classes
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StoredRealization:
    """One realization read back from a :class:`Point`.

    Attributes
    ----------
    index : int
        Realization index (its random stream is ``realization_seeds(seed, ...)[index]``).
    arrays : dict of str -> numpy.ndarray or numpy scalar
        The observables as written (dtype and shape preserved; 0-d values as
        numpy scalars, e.g. ``numpy.float64``).
    attrs : dict
        Additional attributes written with it (e.g. ``elapsed_s``).
    used : bool or None
        Whether the last finished ensemble run used it (None: not recorded).
    """

    index: int
    arrays: dict
    attrs: dict
    used: bool | None


class Point:
    """One parameter combination of a results file: ``/points/<k>``.

    Obtained from :meth:`Store.point`; not constructed directly.
    """

    def __init__(self, store: "Store", index: int):
        self._store = store
        self._index = index

    # -- description ------------------------------------------------------
    @property
    def store(self) -> "Store":
        return self._store

    @property
    def index(self) -> int:
        """Position k of the point in the sweep (0 for a non-sweep run)."""
        return self._index

    @property
    def _group(self):
        return self._store._h5()["points"][str(self._index)]

    @property
    def _realizations(self):
        return self._group["realizations"]

    @property
    def parameters(self) -> dict:
        """The parameters of this point (``{}`` for a non-sweep run)."""
        return _loads(self._group.attrs["parameters"])

    @property
    def seed(self) -> np.random.SeedSequence:
        """Random stream of the point: the root seed, or ``point_seed(root, k)`` in a sweep."""
        if self._store.sweep:
            return point_seed(self._store.seed, self._index)
        return np.random.SeedSequence(self._store.seed)

    def __repr__(self) -> str:
        return f"<Point {self._index} of {self._store.path}: {self.parameters}>"

    # -- realizations -------------------------------------------------------
    def write_realization(self, index: int, arrays: Mapping, attrs: Mapping | None = None,
                          *, overwrite: bool = False) -> None:
        """Write realization ``index`` and mark it complete.

        Parameters
        ----------
        index : int
            Realization index in [0, 999999].
        arrays : dict of str -> array_like
            Observables (numbers or numeric arrays; units as documented by the
            observable, um, s, pN).  Arrays of 4 KiB or more are chunked and
            compressed.
        attrs : dict, optional
            Extra attributes: str, bool, int, float or 1-D numeric arrays.
            ``index``, ``complete`` and ``used`` are reserved.
        overwrite : bool
            Replace a complete realization of the same index (otherwise an
            error).  An incomplete one is always replaced.

        Notes
        -----
        The datasets are written first, then ``complete=True``, then the file
        is flushed: a crash before the flag leaves a group that
        :meth:`completed_indices` ignores.
        """
        self._store._require_writable()
        index = check_integer("index", index, low=0, high=MAX_REALIZATION_INDEX)
        if not isinstance(arrays, Mapping):
            raise ParameterError(
                f"arrays must be a dict of name -> array; got {type(arrays).__name__}")
        data = {}
        for key, value in arrays.items():
            check_name(key, "realization array name")
            data[key] = numeric_array(value, f"realization {index}: {key!r}")
        extra = {}
        for key, value in (attrs or {}).items():
            check_name(key, "realization attribute name")
            if key in _RESERVED_ATTRS or key.endswith(_DIGEST):
                raise ParameterError(
                    f"realization attribute {key!r} is reserved "
                    f"({', '.join(sorted(_RESERVED_ATTRS))}, and names ending in {_DIGEST!r})")
            extra[key] = _attr_value(value, f"realization {index}: attribute {key!r}")
        rg = self._realizations
        name = f"{index:06d}"
        if name in rg:
            if rg[name].attrs.get("complete", False) and not overwrite:
                raise ParameterError(
                    f"realization {index} of point {self._index} is already stored in "
                    f"{self._store.path}; pass overwrite=True to replace it")
            del rg[name]
        # creation order = the task's key order, so a read-back dict matches the original
        group = rg.create_group(name, track_order=True)
        group.attrs["index"] = np.int64(index)
        try:
            filters = self._store._filters
            for key, a in data.items():
                filters.create(group, key, a)
            for key, value in extra.items():
                _set_attr(group.attrs, key, value)
        except BaseException:
            del rg[name]
            raise
        group.attrs["complete"] = True
        self._store.flush()

    def _complete(self, name: str) -> bool:
        return bool(self._realizations[name].attrs.get("complete", False))

    def completed_indices(self) -> list[int]:
        """Indices of the complete realizations, ascending."""
        rg = self._realizations
        return sorted(int(name) for name in rg if self._complete(name))

    def incomplete_indices(self) -> list[int]:
        """Indices of groups without ``complete=True`` (half-written), ascending."""
        rg = self._realizations
        return sorted(int(name) for name in rg if not self._complete(name))

    def discard_incomplete(self) -> list[int]:
        """Delete half-written realizations; returns their indices."""
        bad = self.incomplete_indices()
        if bad:
            self._store._require_writable()
            rg = self._realizations
            for i in bad:
                del rg[f"{i:06d}"]
            self._store.flush()
        return bad

    def has_realization(self, index: int) -> bool:
        """True if realization ``index`` is stored and complete."""
        name = f"{int(index):06d}"
        return name in self._realizations and self._complete(name)

    def read_realization(self, index: int) -> StoredRealization:
        """Read a complete realization (error if absent or incomplete)."""
        index = check_integer("index", index, low=0, high=MAX_REALIZATION_INDEX)
        if not self.has_realization(index):
            raise ParameterError(
                f"realization {index} of point {self._index} is not stored (complete) in "
                f"{self._store.path}; stored: {_ranges(self.completed_indices())}")
        group = self._realizations[f"{index:06d}"]
        arrays = {key: _read_dataset(ds) for key, ds in group.items()}
        attrs = {k: _from_attr(v) for k, v in group.attrs.items()
                 if k not in _RESERVED_ATTRS and not k.endswith(_DIGEST)}
        used = group.attrs.get("used", None)
        return StoredRealization(index, arrays, attrs, None if used is None else bool(used))

    def iter_realizations(self, *, used_only: bool = False) -> Iterator[StoredRealization]:
        """Complete realizations in index order (only ``used=True`` ones if ``used_only``)."""
        for i in self.completed_indices():
            r = self.read_realization(i)
            if not used_only or r.used:
                yield r

    def mark_used(self, indices) -> None:
        """Set ``used`` on every complete realization: True for ``indices``, else False."""
        self._store._require_writable()
        keep = {int(i) for i in indices}
        rg = self._realizations
        for name in rg:
            if self._complete(name):
                rg[name].attrs["used"] = int(name) in keep
        self._store.flush()

    def used_indices(self) -> list[int]:
        """Indices marked ``used=True`` by the last finished ensemble run."""
        rg = self._realizations
        return sorted(int(n) for n in rg
                      if self._complete(n) and bool(rg[n].attrs.get("used", False)))

    # -- summaries and timing --------------------------------------------
    def write_summary(self, summary: Mapping) -> None:
        """Store (replacing) a summary of this point.

        ``summary`` is a nested dict of numbers, strings, None, lists,
        :class:`~polyfem.statistics.Estimate` and numpy arrays.  The scalar
        tree goes to the JSON attribute ``summary.attrs["json"]``; each array
        to a dataset at its key path (``{"msd": {"lag": a}}`` -> dataset
        ``summary/msd/lag``).
        """
        self._store._require_writable()
        _write_summary(self._group, summary, self._store._filters)
        self._store.flush()

    def read_summary(self) -> dict | None:
        """The summary written by :meth:`write_summary` (None if there is none)."""
        return _read_summary(self._group)

    def write_timing(self, record: Mapping | None = None, **fields) -> None:
        """Append one timing record (a JSON object) to the attribute ``timing``.

        One record per run session, e.g. ``executor``, ``workers``, ``wall_s``
        (s), ``realizations_computed``, ``mean_realization_s`` (s).
        """
        self._store._require_writable()
        rec = dict(record or {})
        rec.update(fields)
        history = self.read_timing()
        history.append(rec)
        _set_attr(self._group.attrs, "timing", _dumps(history, "timing"))
        self._store.flush()

    def read_timing(self) -> list[dict]:
        """All timing records, oldest first."""
        text = self._group.attrs.get("timing", None)
        return [] if text is None else _loads(text)


class Store:
    """An HDF5 results file (see ``docs/results.md`` for the layout).

    Use :meth:`create`, :meth:`open` or :meth:`open_or_create`; the store is
    a context manager that closes the file.

    Examples
    --------
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "out.h5")
    >>> with Store.create(path, "L = 10 # um", sha256_hex("L=10"), 7, {}) as s:
    ...     s.point(0).write_realization(0, {"tip_y": np.zeros(3)})
    ...     s.point(0).completed_indices()
    [0]
    """

    def __init__(self, file: h5py.File, path: Path, compression="gzip"):
        # private: use create / open / open_or_create
        self._file = file
        self._path = path
        self._live = False
        self._filters = _Filters(compression)
        self._check_format()

    # -- construction ---------------------------------------------------------
    @classmethod
    def create(cls, path, scene_text: str, scene_hash: str, seed: int, provenance=None,
               points=None, *, overwrite: bool = False, compression="gzip") -> "Store":
        """Create a new results file.

        Parameters
        ----------
        path : path-like
            File to create.  An existing file is an error unless ``overwrite``.
        scene_text : str
            The scene file, verbatim.
        scene_hash : str
            SHA-256 hex digest (64 lowercase hex digits) of the caller's
            canonical serialization of the scene (see :func:`sha256_hex`);
            used to refuse mixing results of different scenes.
        seed : int
            Root seed in [0, 2**128).
        provenance : dict, optional
            JSON-serialisable provenance; default :func:`polyfem.provenance.provenance`.
        points : list of dict, optional
            Parameters of each sweep point.  None (default) for a non-sweep
            run: one point ``0`` with parameters ``{}`` whose stream is the
            root seed; with a list, point k uses ``point_seed(seed, k)``.
        overwrite : bool
            Replace an existing file.
        compression : {"gzip", "lzf", None}
            Filter for arrays of 4 KiB or more (gzip level 4 with shuffle
            by default: readable by every HDF5 tool; lzf is faster but
            needs h5py to read).
        """
        path = Path(path)
        if not isinstance(scene_text, str):
            raise ParameterError(f"scene_text must be a str; got {type(scene_text).__name__}")
        scene_hash = _check_hash(scene_hash)
        seed = check_seed(seed)
        if provenance is None:
            from polyfem.provenance import provenance as _provenance
            provenance = _provenance()
        prov_text = _dumps(provenance, "provenance")
        sweep = points is not None
        if points is None:
            params = [{}]
        else:
            params = list(points)
            if not params:
                raise ParameterError("points must hold at least one parameter dict; got none")
            for k, p in enumerate(params):
                if not isinstance(p, Mapping):
                    raise ParameterError(f"points[{k}] must be a dict of parameters; got {p!r}")
        param_texts = [_dumps(dict(p), f"points[{k}]", True) for k, p in enumerate(params)]
        _Filters(compression)
        if path.is_dir():
            raise FileError(f"{path} is a directory; give a file name for the results")
        if path.exists() and not overwrite:
            raise FileError(
                f"{path} already exists; use Store.open(path, 'a') or Store.open_or_create to "
                "resume it, or overwrite=True to replace it")
        try:
            f = h5py.File(path, "w", libver=_LIBVER)
        except OSError as exc:
            raise FileError(f"cannot create results file {path}: {_short(exc)}") from None
        try:
            a = f.attrs
            _set_attr(a, "format", FORMAT)
            a["format_version"] = np.int64(FORMAT_VERSION)
            _set_attr(a, "scene_text", scene_text)
            _set_attr(a, "scene_hash", scene_hash)
            _set_attr(a, "seed", str(seed))
            _set_attr(a, "provenance", prov_text)
            _set_attr(a, "created_utc", _utc_now())
            a["sweep"] = sweep
            a["n_points"] = np.int64(len(params))
            _set_attr(a, "resumes", "[]")
            pts = f.create_group("points")
            for k, text in enumerate(param_texts):
                g = pts.create_group(str(k))
                g.attrs["index"] = np.int64(k)
                _set_attr(g.attrs, "parameters", text)
                key = point_seed(seed, k).spawn_key if sweep else ()
                g.attrs["seed_spawn_key"] = np.array(key, dtype=np.int64)
                g.create_group("realizations")
            f.flush()
        except BaseException:
            f.close()
            raise
        return cls(f, path, compression)

    @classmethod
    def open(cls, path, mode: str = "r", *, scene_hash: str | None = None,
             seed: int | None = None, provenance=None, compression="gzip",
             _points=False) -> "Store":
        """Open an existing results file.

        Parameters
        ----------
        path : path-like
            The file.
        mode : {"r", "a", "r+"}
            Read only, or read and write ("a" and "r+" are the same: the file
            must exist).
        scene_hash, seed : optional
            If given, must equal the stored values, else :class:`ParameterError`
            ("refusing to mix: ...") -- pass them when resuming.
        provenance : dict, optional
            In a writable mode, appended to the root attribute ``resumes``
            (the provenance of each session that reopened the file).
        compression : {"gzip", "lzf", None}
            Filter for arrays written in this session.

        Raises
        ------
        FileError
            The file is missing, not a readable HDF5 file, damaged (see
            :meth:`verify`; checked read-only before any write), read-only
            for a writable mode, or open for writing by another process.
        ParameterError
            A different scene or seed ("refusing to mix").

        Notes
        -----
        In mode "r" a file that another process has open for writing (a run
        in progress) is opened without the HDF5 lock; :attr:`being_written`
        is then True.
        """
        path = Path(path)
        mode = check_choice("mode", mode, ["r", "a", "r+"])
        _check_readable(path)
        if mode != "r":
            cls._probe(path, scene_hash, seed, _points)
        f, live = _open_h5(path, mode)
        try:
            try:
                store = cls(f, path, compression)
            except ParameterError:
                raise
            except _READ_ERRORS as exc:
                raise _damaged(path, "root attributes", exc) from None
            store._live = live
            store._check_identity(scene_hash, seed)
            if provenance is not None and mode != "r":
                resumes = store.resumes
                resumes.append(provenance)
                _set_attr(f.attrs, "resumes", _dumps(resumes, "provenance"))
                f.flush()
        except BaseException:
            f.close()
            raise
        return store

    @classmethod
    def open_or_create(cls, path, scene_text: str, scene_hash: str, seed: int,
                       provenance=None, points=None, *, compression="gzip") -> "Store":
        """Resume ``path`` if it exists (same scene, seed and points), else create it.

        The checks of :meth:`open` apply, and the stored sweep points must
        have the same parameters as ``points``.  ``provenance`` (default:
        collected now) is recorded at creation or appended to ``resumes``.
        """
        path = Path(path)
        if not path.exists():
            return cls.create(path, scene_text, scene_hash, seed, provenance, points,
                              compression=compression)
        if provenance is None:
            from polyfem.provenance import provenance as _provenance
            provenance = _provenance()
        return cls.open(path, "a", scene_hash=scene_hash, seed=seed, provenance=provenance,
                        compression=compression, _points=points)

    @classmethod
    def check_resumable(cls, path, scene_hash: str, seed: int, points=None) -> None:
        """Raise what :meth:`open_or_create` would raise on ``path``, without
        writing: a different scene, seed or set of points, a damaged,
        read-only or locked file.  Nothing if ``path`` does not exist."""
        path = Path(path)
        if path.exists() or path.is_symlink():
            cls._probe(path, scene_hash, seed, points)

    @classmethod
    def _probe(cls, path, scene_hash, seed, points):
        """Every check of a resume, read-only: identity, sweep points (unless
        ``points`` is False), structure and checksums, lock, permissions."""
        with cls.open(path, "r", scene_hash=scene_hash, seed=seed) as probe:
            if probe.being_written:
                raise FileError(f"{path} is open for writing by another process (a run in "
                                "progress?); wait for it to finish or write to a new file")
            probe.verify()
            if points is not False:
                wanted = None if points is None else [_dumps(dict(p), f"points[{k}]", True)
                                                      for k, p in enumerate(points)]
                have = [_dumps(p.parameters, "parameters", True) for p in probe.points]
                if (wanted is None) != (not probe.sweep) or (wanted is not None
                                                             and wanted != have):
                    raise ParameterError(
                        f"refusing to mix: {path} holds a different set of sweep points "
                        f"({len(have)} stored{'' if probe.sweep else ', no sweep'})")
        if not os.access(path, os.W_OK):
            raise FileError(f"cannot write to {path}: the file is read-only; copy it to a "
                            "writable place or write to a new file")

    # -- checks -----------------------------------------------------------------
    def _check_format(self):
        a = self._file.attrs
        if a.get("format", None) != FORMAT:
            raise ParameterError(f"{self._path} is not a polyfem results file "
                                 f"(attribute format != {FORMAT!r})")
        version = int(a.get("format_version", -1))
        if not 1 <= version <= FORMAT_VERSION:
            raise ParameterError(
                f"{self._path} has format_version {version}; this polyfem reads versions "
                f"1 to {FORMAT_VERSION} (written by a newer polyfem?)")

    def _check_identity(self, scene_hash, seed):
        if scene_hash is not None:
            scene_hash = _check_hash(scene_hash)
            if scene_hash != self.scene_hash:
                raise ParameterError(
                    f"refusing to mix: {self._path} was produced by a different scene "
                    f"(hash {self.scene_hash}; this scene has hash {scene_hash}); "
                    "write to a new file")
        if seed is not None:
            seed = check_seed(seed)
            if seed != self.seed:
                raise ParameterError(
                    f"refusing to mix: {self._path} was produced with seed {self.seed}; "
                    f"got seed {seed}; write to a new file")

    def _require_writable(self):
        if not self._file:
            raise ParameterError(f"results file {self._path} is closed")
        if self._file.mode != "r+":
            raise ParameterError(f"results file {self._path} is open read-only; "
                                 "open it with mode 'a' to write")

    def _h5(self) -> h5py.File:
        if not self._file:
            raise ParameterError(f"results file {self._path} is closed")
        return self._file

    def update_scene_text(self, scene_text: str) -> None:
        """Store the scene text of this session (a resume of the same scene, e.g.
        with more realizations given by ``--set``), keeping the earlier texts
        in the root attribute ``scene_text_history`` (JSON list, oldest first)."""
        self._require_writable()
        if not isinstance(scene_text, str):
            raise ParameterError(f"scene_text must be a str; got {type(scene_text).__name__}")
        old = self.scene_text
        if old == scene_text:
            return
        a = self._file.attrs
        history = _loads(a["scene_text_history"]) if "scene_text_history" in a else []
        history.append(old)
        _set_attr(a, "scene_text_history", _dumps(history, "scene_text_history"))
        _set_attr(a, "scene_text", scene_text)
        self.flush()

    # -- integrity ------------------------------------------------------------
    def verify(self) -> dict:
        """Check the file's own structure and every checksum; return counts.

        The structure: the root attributes of the layout with their types, the
        groups ``/points/0 .. n-1`` with their attributes, realization groups
        named by their index, summaries whose JSON parses and whose arrays
        exist.  The data: every dataset of every complete realization and
        summary is read, so HDF5 verifies its Fletcher-32 checksum (format
        version 2; compact 0-d datasets and all metadata are covered by the
        object-header checksums).  Half-written realizations are not read.

        Returns
        -------
        dict
            ``{"points": n, "realizations": complete, "datasets": read,
            "unchecksummed": datasets without a checksum (files of version 1)}``.

        Raises
        ------
        FileError
            One line: the file, the first damaged object and what is wrong.
        """
        return _verify(self)

    # -- root attributes ----------------------------------------------------
    @property
    def path(self) -> Path:
        return self._path

    @property
    def being_written(self) -> bool:
        """True if another process held the file open for writing when it was
        opened (a run in progress): it was opened without a lock, and what it
        shows is the state of the writer's last flush (see docs/results.md)."""
        return self._live

    @property
    def writable(self) -> bool:
        return bool(self._file) and self._file.mode == "r+"

    @property
    def format_version(self) -> int:
        return int(self._h5().attrs["format_version"])

    @property
    def scene_text(self) -> str:
        return _from_attr(self._h5().attrs["scene_text"])

    @property
    def scene_hash(self) -> str:
        return _from_attr(self._h5().attrs["scene_hash"])

    @property
    def seed(self) -> int:
        """Root seed (stored as a decimal string: it may exceed 64 bits)."""
        return int(_from_attr(self._h5().attrs["seed"]))

    @property
    def provenance(self) -> dict:
        """Provenance recorded at creation."""
        return _loads(self._h5().attrs["provenance"])

    @property
    def resumes(self) -> list:
        """Provenance of each later session that reopened the file for writing."""
        return _loads(self._h5().attrs.get("resumes", "[]"))

    @property
    def created_utc(self) -> str:
        return _from_attr(self._h5().attrs["created_utc"])

    @property
    def sweep(self) -> bool:
        return bool(self._h5().attrs["sweep"])

    # -- points -------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._h5().attrs["n_points"])

    def point(self, k: int = 0) -> Point:
        """Point ``k`` (default 0, the only point of a non-sweep run)."""
        k = check_integer("point", k, low=0, high=len(self) - 1)
        return Point(self, k)

    @property
    def points(self) -> tuple:
        return tuple(Point(self, k) for k in range(len(self)))

    def __iter__(self):
        return iter(self.points)

    # -- run-level summary ----------------------------------------------------
    def write_summary(self, summary: Mapping) -> None:
        """Store (replacing) a run-level summary at ``/summary``.

        Same encoding as :meth:`Point.write_summary`.
        """
        self._require_writable()
        _write_summary(self._file, summary, self._filters)
        self.flush()

    def read_summary(self) -> dict | None:
        return _read_summary(self._h5())

    # -- file ---------------------------------------------------------------------
    def flush(self) -> None:
        if self._file and self._file.mode == "r+":
            self._file.flush()

    def close(self) -> None:
        if self._file:
            self._file.close()

    @property
    def closed(self) -> bool:
        return not self._file

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else ("writable" if self.writable else "read-only")
        return f"<Store {self._path} ({state})>"


# ---------------------------------------------------------------------------
# opening and integrity
# ---------------------------------------------------------------------------
#: what h5py raises on a damaged file (metadata checksum, filter failure,
#: truncated object, undecodable attribute ...)
_READ_ERRORS = (OSError, KeyError, ValueError, RuntimeError, TypeError, IndexError,
                AttributeError, UnicodeDecodeError, json.JSONDecodeError)


def _short(exc) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _damaged(path, where: str, exc) -> FileError:
    why = exc if isinstance(exc, str) else _short(exc)
    return FileError(f"{path} is damaged: {where}: {why}; it was not modified (restore it "
                     "from a copy, or write a new results file)")


def _check_readable(path: Path) -> None:
    if not path.exists():
        raise FileError(f"no results file at {path}")
    if path.is_dir():
        raise FileError(f"{path} is a directory, not a results file (HDF5)")
    if not os.access(path, os.R_OK):
        raise FileError(f"cannot read {path}: permission denied")
    try:
        hdf5 = h5py.is_hdf5(str(path))
    except OSError as exc:
        raise FileError(f"cannot read {path}: {_short(exc)}") from None
    if not hdf5:
        raise FileError(f"cannot open {path}: not an HDF5 file (no HDF5 signature); a polyfem "
                        "results file is written by `polyfem run`")


def _lock_error(exc) -> bool:
    text = str(exc)
    return getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK) or \
        "unable to lock file" in text


def _writer_active(path: Path) -> bool:
    """True while another process holds the HDF5 write lock on ``path``."""
    try:
        h5py.File(path, "r").close()
    except OSError as exc:
        return _lock_error(exc)
    return False


def _open_h5(path: Path, mode: str):
    """(h5py.File, being_written) -- a read falls back to no lock while a writer holds one."""
    try:
        if mode == "r":
            return h5py.File(path, "r"), False
        return h5py.File(path, "r+", libver=_LIBVER), False
    except OSError as exc:
        if _lock_error(exc):
            if mode != "r":
                raise FileError(f"{path} is in use by another process (a run writing it, or a "
                                "reader holding it); wait for it, or write to a new file") \
                    from None
            try:
                return h5py.File(path, "r", locking=False), True
            except OSError as exc2:
                exc = exc2
        raise FileError(f"cannot open {path} as an HDF5 results file: {_short(exc)}") from None


_ROOT_ATTRS = {"format": str, "format_version": Integral, "scene_text": str,
               "scene_hash": str, "seed": str, "provenance": str, "created_utc": str,
               "sweep": (bool, np.bool_), "n_points": Integral, "resumes": str}
_NAME6 = re.compile(r"[0-9]{6}")


def _verify(store: "Store") -> dict:
    path = store.path
    counts = {"points": 0, "realizations": 0, "datasets": 0, "unchecksummed": 0}
    where = "root attributes"
    try:
        f = store._h5()
        attrs = {k: _from_attr(v) for k, v in f.attrs.items()}
        for key, kind in _ROOT_ATTRS.items():
            if key not in attrs:
                raise _damaged(path, where, f"attribute {key!r} missing")
            if not isinstance(attrs[key], kind):
                raise _damaged(path, where, f"attribute {key!r} has type "
                                            f"{type(attrs[key]).__name__}")
        _check_hash(attrs["scene_hash"])
        check_seed(int(attrs["seed"]))
        _loads(attrs["provenance"])
        if not isinstance(_loads(attrs["resumes"]), list):
            raise _damaged(path, where, "attribute 'resumes' is not a JSON list")
        version = int(attrs["format_version"])
        texts = _check_texts if version >= 2 else (lambda attrs: None)
        texts(f.attrs)
        n = int(attrs["n_points"])
        if "summary" in f:
            where = "/summary"
            counts["datasets"] += _verify_summary(f["summary"], counts)
        where = "/points"
        names = sorted(f["points"], key=lambda k: (len(k), k))
        if names != [str(k) for k in range(n)]:
            raise _damaged(path, where, f"groups {names[:5]} do not match n_points = {n}")
        for k in range(n):
            where = f"/points/{k}"
            g = f["points"][str(k)]
            if int(g.attrs["index"]) != k:
                raise _damaged(path, where, f"attribute index = {int(g.attrs['index'])}")
            texts(g.attrs)
            if not isinstance(_loads(g.attrs["parameters"]), dict):
                raise _damaged(path, where, "parameters are not a JSON object")
            np.asarray(g.attrs["seed_spawn_key"], dtype=np.int64)
            if "timing" in g.attrs:
                _loads(g.attrs["timing"])
            if "summary" in g:
                where = f"/points/{k}/summary"
                _verify_summary(g["summary"], counts)
            rg = g["realizations"]
            for name in rg:
                where = f"/points/{k}/realizations/{name}"
                if not _NAME6.fullmatch(name):
                    raise _damaged(path, where, "not a six-digit realization index")
                r = rg[name]
                if not isinstance(r, h5py.Group):
                    raise _damaged(path, where, "not a group")
                if not bool(r.attrs.get("complete", False)):
                    continue  # half-written: ignored by readers, replaced by a resume
                if int(r.attrs["index"]) != int(name):
                    raise _damaged(path, where, f"attribute index = {int(r.attrs['index'])}")
                texts(r.attrs)
                for key, ds in r.items():
                    where = f"/points/{k}/realizations/{name}/{key}"
                    _verify_dataset(ds, version, counts)
                counts["realizations"] += 1
            counts["points"] += 1
    except FileError:
        raise
    except ParameterError as exc:
        raise _damaged(path, where, exc) from None
    except _READ_ERRORS as exc:
        raise _damaged(path, where, exc) from None
    return counts


def _verify_dataset(ds, version: int, counts: dict) -> None:
    if not isinstance(ds, h5py.Dataset):
        raise ValueError("not a dataset")
    if ds.shape and ds.size and not ds.fletcher32:
        if version >= 2:
            raise ValueError("dataset without its Fletcher-32 checksum")
        counts["unchecksummed"] += 1
    ds[()]  # HDF5 verifies the checksum of every chunk it reads
    counts["datasets"] += 1


def _verify_summary(group, counts: dict) -> int:
    version = int(group.file.attrs["format_version"])
    if version >= 2:
        _check_texts(group.attrs)
    tree = _loads(group.attrs["json"])
    refs = []

    def walk(obj):
        if isinstance(obj, dict):
            if set(obj) == {"$array"}:
                refs.append(obj["$array"])
            for v in obj.values():
                walk(v)
        elif isinstance(obj, list):
            for v in obj:
                walk(v)

    walk(tree)
    for ref in refs:
        _verify_dataset(group[ref], version, counts)
    return 0


def read_verified(path, reader, *, attempts: int = 8, delay_s: float = 0.25):
    """``reader(store)`` on a verified, read-only :class:`Store` of ``path``.

    A file that a run is writing is opened without the lock
    (:attr:`Store.being_written`); its writer flushes a consistent state after
    each realization, so a check that fails there is retried (``attempts``
    times, ``delay_s`` apart) before the file is called damaged.

    Raises
    ------
    FileError
        Missing, unreadable or damaged file (one line).
    """
    path = Path(path)
    for attempt in range(attempts):
        try:
            with Store.open(path, "r") as store:
                store.verify()
                try:
                    return reader(store)
                except ParameterError:
                    raise
                except _READ_ERRORS as exc:
                    raise _damaged(path, "while reading", exc) from None
        except FileError:
            if attempt == attempts - 1 or not _writer_active(path):
                raise
        time.sleep(delay_s)
    raise AssertionError("unreachable")  # pragma: no cover



def _check_hash(scene_hash) -> str:
    if not isinstance(scene_hash, str) or not _HEX64.fullmatch(scene_hash):
        raise ParameterError(
            "scene_hash must be a SHA-256 hex digest (64 lowercase hex digits, see "
            f"polyfem.store.sha256_hex); got {scene_hash!r}")
    return scene_hash


def _ranges(indices) -> str:
    """'0-4, 7, 9-10' for [0, 1, 2, 3, 4, 7, 9, 10]."""
    if not indices:
        return "none"
    parts, start, prev = [], indices[0], indices[0]
    for i in list(indices[1:]) + [None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if i is not None:
            start = prev = i
    return ", ".join(parts)
