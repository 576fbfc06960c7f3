"""Per-tick record of a closed-loop run, written to disk as it goes.

A :class:`LogWriter` buffers ticks and writes every ``flush_every`` ticks one
chunk ``log.parts/part-NNNNN.npz`` (stored uncompressed: deflating floats is
slow and saves a third); :meth:`LogWriter.close` (call it in a ``finally``
block) writes the remaining ticks, assembles ``log.npz`` (compressed) from the
chunks on disk and removes them.  Files hold plain arrays only (no pickles);
the metadata is a JSON string under the key ``metadata``.

What survives what
    Every file is written under a temporary name in its folder and renamed
    into place (:func:`taut.atomic.atomic_write`), so a chunk or ``log.npz``
    on disk is always complete: a run killed at any instant (SIGKILL, a power
    cut after the fsync) leaves its complete chunks, and at most one
    temporary file, which :func:`load_log` ignores, saying so.  A chunk is
    renamed into place as soon as it is written and fsync'ed (with its
    folder) by a thread while the run goes on, one chunk at a time, a failure
    raised at the next chunk or at :meth:`LogWriter.close`: a power cut
    before that fsync can leave a damaged chunk under its name, which
    :func:`load_log` finds (every member's CRC) and skips, saying so, as it
    skips any unreadable chunk; ``log.npz`` is fsync'ed before its rename.
    :func:`load_log` prefers ``log.npz`` and falls back to the chunks when it
    is missing, unreadable or shorter than they are.

Memory
    With a folder the writer holds one chunk (``flush_every`` ticks, about
    2.8 KB per tick for the crane) whatever the length of the run:
    ``log.npz`` is assembled column by column, streaming each column from the
    chunk files into the archive, and the returned log reads a column from
    ``log.npz`` when it is first asked for.  Without a folder
    (``run_closed_loop(..., out_dir=None)``) every chunk stays in memory: the
    log *is* the arrays.

Fields written by :mod:`taut.sim.closed_loop` (K ticks, n states, m wrench
rows, c cables): ``t`` (K,), ``x``, ``xdot``, ``x_d``, ``xdot_d``, ``xddot_d``
(K, n), ``wrench`` (K, m), ``sliding``, ``gains`` (K, m), ``disturbance_bound``
(K, n), ``tensions`` (K, c), ``status`` (K,) str, ``solve_time`` (K,) s (the back-end
call alone), ``allocation_time`` (K,) s (the whole allocation of the tick: problem
construction, back-end, verification, LP and fallback),
``wrench_residual`` (K,), ``m_interval`` (K, 2) and ``m`` (K,) (NaN unless
r = 1), ``psi_b`` (K,), ``psi_target`` (K,), and the allocation inputs
``alloc_W`` (K, m, c), ``alloc_w`` (K, m), ``alloc_term_a`` (K, c),
``alloc_term_b`` (K,), with ``rho``, ``t_min``, ``t_max`` in the metadata.  A spatial run with a
``[sensing]`` table adds what its controller saw (:mod:`taut.sim.sensing`): ``x_estimated``,
``xdot_estimated`` (K, 6), ``estimation_error`` (K, 4), ``lengths_measured`` (K, c), ``fk_status`` (K,) str,
``fk_residual`` (K,) m, ``fk_iterations`` (K,).
"""

from __future__ import annotations

import os
import shutil
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import NDArray

from taut.atomic import atomic_write, fsync_folder, temporary_glob, temporary_name
from taut.errors import ConfigError, RunLogError
from taut.io import dumps_json, loads_json

LOG_FILE = "log.npz"
PARTS_DIR = "log.parts"
_METADATA = "metadata"

#: What reading a damaged archive can raise (truncated, corrupt, not an archive, a member missing).
_READ_ERRORS = (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error)


@dataclass
class SimulationLog:
    """Arrays of a run (one row per tick) and its metadata.

    Parameters
    ----------
    arrays : mapping of str -> array
        Per-tick fields (see the module docstring).  A log read from
        ``log.npz`` reads each field from the file when it is first asked for
        and keeps it.
    metadata : dict
        JSON-able run description: dof and cable names, controlled states,
        ``rho``, ``t_min``, ``t_max``, back-end, stop reason, config; a log
        recovered from its chunks also has ``parts_skipped`` (how many chunk
        files were incomplete or unreadable) and ``skipped_files``.
    """

    arrays: Mapping[str, NDArray[Any]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> NDArray[Any]:
        return self.arrays[key]

    def __contains__(self, key: str) -> bool:
        return key in self.arrays

    def __len__(self) -> int:
        return 0 if "t" not in self.arrays else int(self.arrays["t"].shape[0])

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (an ``.npz``) with the arrays and the metadata, atomically.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        Path
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_npz(path, dict(self.arrays), self.metadata)
        return path


class _StoredColumns(Mapping[str, NDArray[Any]]):
    """The fields of a ``log.npz``, each read on first access and kept.

    The archive stays open, so the columns stay readable if the file is
    replaced or removed later (POSIX); pickling gives the plain arrays.
    """

    def __init__(self, archive: Any, path: Path) -> None:
        self._archive = archive
        self._path = path
        self._keys = [key for key in archive.files if key != _METADATA]
        self._loaded: dict[str, NDArray[Any]] = {}

    def __getitem__(self, key: str) -> NDArray[Any]:
        if key not in self._loaded:
            if key not in self._keys:
                raise KeyError(key)
            try:
                self._loaded[key] = self._archive[key]
            except _READ_ERRORS as error:
                raise RunLogError(f"{self._path}: field {key!r} unreadable ({type(error).__name__}: {error})"
                                  ) from None
        return self._loaded[key]

    def __contains__(self, key: object) -> bool:
        return key in self._keys            # without reading the field (Mapping's default would)

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __reduce__(self) -> tuple[type, tuple[dict[str, NDArray[Any]]]]:
        return dict, ({key: self[key] for key in self._keys},)


def _metadata_array(metadata: Mapping[str, Any]) -> NDArray[Any]:
    return np.array(dumps_json(metadata))


#: One member of an archive being written: name, dtype, shape of the whole, and its pieces in order.
_Column = tuple[str, "np.dtype[Any]", tuple[int, ...], Iterable[NDArray[Any]]]


def _write_archive(path: Path, metadata: Mapping[str, Any], columns: Iterable[_Column],
                   compression: int = zipfile.ZIP_DEFLATED) -> None:
    """An ``.npz`` (what ``np.savez_compressed`` writes, readable by ``np.load``; with ``zipfile.ZIP_STORED``
    what ``np.savez`` writes), atomically, one member at a time and each member piece by piece, so that a
    column is never held whole."""
    with atomic_write(path) as handle:
        _archive_into(handle, metadata, columns, compression)


def _archive_into(handle: IO[Any], metadata: Mapping[str, Any], columns: Iterable[_Column],
                  compression: int) -> None:
    """:func:`_write_archive` into an open binary file."""
    meta = _metadata_array(metadata)
    with zipfile.ZipFile(handle, mode="w", compression=compression, allowZip64=True) as archive:
        for key, dtype, shape, pieces in [(_METADATA, meta.dtype, meta.shape, [meta]), *columns]:
            header = {"descr": npy_format.dtype_to_descr(dtype), "fortran_order": False, "shape": shape}
            with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
                npy_format.write_array_header_1_0(member, header)
                for piece in pieces:
                    member.write(np.ascontiguousarray(piece, dtype=dtype).tobytes())


def _write_npz(path: Path, arrays: Mapping[str, NDArray[Any]], metadata: Mapping[str, Any],
               compression: int = zipfile.ZIP_DEFLATED) -> None:
    _write_archive(path, metadata, _npz_columns(arrays), compression)


def _npz_columns(arrays: Mapping[str, NDArray[Any]]) -> list[_Column]:
    return [(key, value.dtype, value.shape, [value]) for key, value in arrays.items()]


def _make_durable(path: Path) -> None:
    """fsync a file written in full and renamed into place, then its folder (the rename)."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
    fsync_folder(path.parent)


def _column_of(paths: list[Path], key: str) -> Iterator[NDArray[Any]]:
    """One field of each chunk file in turn (one chunk's column in memory at a time)."""
    for path in paths:
        with np.load(path, allow_pickle=False) as chunk:
            yield chunk[key]


def _load_npz(path: Path) -> Any:
    """``np.load`` of an ``.npz`` that may be damaged (numpy leaves the file open when it is no zip archive)."""
    if not zipfile.is_zipfile(path):
        raise RunLogError("not a zip archive (no central directory: its write was cut off)")
    return np.load(path, allow_pickle=False)


def _read_npz(path: Path) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    """Every array of an archive (each member read to its end, so its CRC is checked) and its metadata."""
    with _load_npz(path) as data:
        arrays = {key: data[key] for key in data.files if key != _METADATA}
        metadata = loads_json(str(data[_METADATA])) if _METADATA in data.files else {}
    return arrays, metadata


def _ticks(arrays: Mapping[str, NDArray[Any]], source: Path) -> int:
    """The common length of the per-tick arrays; ValueError if they disagree."""
    lengths = {key: value.shape[0] if value.ndim else -1 for key, value in arrays.items()}
    if len(set(lengths.values())) > 1 or -1 in lengths.values():
        raise RunLogError(f"{source}: fields of different lengths {lengths}")
    return next(iter(lengths.values()), 0)


def _member_rows(archive: Any, key: str) -> int:
    """Rows of one member of an open ``.npz``, from its header and the archive's directory alone; ValueError
    if the member holds fewer bytes than its header announces (an array whose write was cut short)."""
    with archive.zip.open(f"{key}.npy") as member:
        version = npy_format.read_magic(member)
        read_header = npy_format.read_array_header_1_0 if version == (1, 0) else npy_format.read_array_header_2_0
        shape, _, dtype = read_header(member)
        expected = member.tell() + int(np.prod(shape)) * dtype.itemsize
    stored = archive.zip.getinfo(f"{key}.npy").file_size
    if stored != expected:
        raise RunLogError(f"field {key!r} holds {stored} bytes, its header announces {expected}")
    if key != _METADATA and not shape:
        raise RunLogError(f"field {key!r} is not per tick (shape {shape})")
    return int(shape[0]) if shape else 0


def _open_log_file(path: Path, verify: bool = False) -> SimulationLog:
    """``log.npz`` as a log whose columns are read on demand; ValueError (or an OSError) if it is damaged.

    The check reads the metadata and every member's header and size (all
    fields as many rows as ``t``, each as many bytes as its header says); with
    ``verify`` every member is decompressed and its CRC checked too.
    """
    archive = _load_npz(path)
    try:
        rows = {key: _member_rows(archive, key) for key in archive.files}
        metadata = loads_json(str(archive[_METADATA]))
        rows.pop(_METADATA)
        if rows and ("t" not in rows or len(set(rows.values())) > 1):
            raise RunLogError(f"fields of different lengths {rows}")
        if verify and (bad := archive.zip.testzip()) is not None:
            raise RunLogError(f"member {bad} fails its CRC check")
    except BaseException:
        archive.close()
        raise
    return SimulationLog(_StoredColumns(archive, path), metadata)


def _part_index(path: Path) -> int:
    return int(path.stem.partition("-")[2])


def _part_files(parts: Path) -> tuple[list[Path], list[Path]]:
    """The chunk files of a ``log.parts`` folder in tick order, and the temporary files of unfinished writes."""
    complete = sorted((p for p in parts.glob("part-*.npz") if p.stem.partition("-")[2].isdigit()), key=_part_index)
    unfinished = sorted(parts.glob(temporary_glob("part-*.npz")))
    return complete, unfinished


def _from_parts(parts: Path, reason: str) -> SimulationLog:
    """Every readable chunk of ``parts``, concatenated; each file skipped is named in a warning."""
    complete, unfinished = _part_files(parts)
    chunks: list[dict[str, NDArray[Any]]] = []
    metadata: dict[str, Any] = {}
    skipped = [(path, "incomplete: the writer stopped while writing it") for path in unfinished]
    for path in complete:
        try:
            arrays, part_metadata = _read_npz(path)
            _ticks(arrays, path)
            if chunks and set(arrays) != set(chunks[0]):
                raise RunLogError(f"fields {sorted(set(arrays) ^ set(chunks[0]))} differ from the other chunks")
        except _READ_ERRORS as error:
            skipped.append((path, f"unreadable ({type(error).__name__}: {error})"))
            continue
        chunks.append(arrays)
        metadata = part_metadata
    for path, why in skipped:
        warnings.warn(f"{path}: chunk ignored, {why}", RuntimeWarning, stacklevel=3)
    if not chunks:
        raise RunLogError(f"{parts.parent}: no readable log ({reason}; no complete chunk in {parts.name}/)")
    arrays = {key: np.concatenate([chunk[key] for chunk in chunks]) for key in chunks[0]}
    metadata.update(parts_skipped=len(skipped), skipped_files=[path.name for path, _ in skipped])
    return SimulationLog(arrays, metadata)


def _chunks_overview(parts: Path) -> tuple[set[str], int]:
    """The fields and the number of ticks of the readable chunks of ``parts``, from their headers."""
    fields: set[str] = set()
    total = 0
    for path in _part_files(parts)[0]:
        try:
            with _load_npz(path) as archive:
                total += _member_rows(archive, "t")
                fields.update(key for key in archive.files if key != _METADATA)
        except _READ_ERRORS:
            continue
    return fields, total


def load_log(path: str | Path) -> SimulationLog:
    """Read a run's log: a ``log.npz``, or a run folder (its ``log.npz``, or the chunks a stopped run left).

    In a folder, ``log.npz`` is read unless it is missing, damaged (a
    ``RuntimeWarning`` says why) or holds fewer ticks than the chunks next to
    it; then every complete chunk of ``log.parts/`` is read, and each chunk
    file that is incomplete (a temporary file of a write that was cut off) or
    unreadable is skipped with a ``RuntimeWarning`` naming it and counted in
    ``metadata["parts_skipped"]``.

    Parameters
    ----------
    path : str or Path
        A run folder or an ``.npz`` file.

    Returns
    -------
    SimulationLog
        Read from ``log.npz``, its fields are loaded on first access.

    Raises
    ------
    FileNotFoundError
        If there is no log at ``path``.
    RunLogError
        If nothing readable is left (``log.npz`` damaged and no complete chunk).
    """
    path = Path(path)
    if not path.is_dir():
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file or folder")
        try:
            return _open_log_file(path)
        except _READ_ERRORS as error:
            raise RunLogError(f"{path}: not a readable log ({type(error).__name__}: {error})") from None
    log_file, parts = path / LOG_FILE, path / PARTS_DIR
    if not log_file.is_file() and not parts.is_dir():
        raise FileNotFoundError(f"{path}: no {LOG_FILE} and no {PARTS_DIR}/")
    if not log_file.is_file():
        return _from_parts(parts, f"no {LOG_FILE}")
    if not parts.is_dir():
        try:
            return _open_log_file(log_file)
        except _READ_ERRORS as error:
            raise RunLogError(f"{path}: no readable log ({LOG_FILE} unreadable: {type(error).__name__}: {error}; "
                              f"no {PARTS_DIR}/)") from None
    # Both: the writer was stopped after renaming log.npz into place and before removing the chunks (then
    # log.npz is whole), or log.npz beside them is damaged.  Check it in full.
    try:
        log = _open_log_file(log_file, verify=True)
    except _READ_ERRORS as error:
        reason = f"unreadable ({type(error).__name__}: {error})"
    else:
        fields, ticks = _chunks_overview(parts)
        if set(log.arrays) >= fields and len(log) >= ticks:
            return log
        reason = (f"it holds {len(log)} ticks and {len(log.arrays)} fields, the chunks next to it {ticks} ticks "
                  f"and {len(fields)} fields")
    warnings.warn(f"{log_file}: ignored, {reason}; reading the chunks in {parts} instead", RuntimeWarning,
                  stacklevel=2)
    return _from_parts(parts, f"{LOG_FILE} {reason}")


class LogWriter:
    """Collects ticks; with a folder, writes them in chunks as the run goes.

    Parameters
    ----------
    folder : path or None
        Where ``log.npz`` (and the chunks) go; None keeps the log in memory.
    flush_every : int
        Ticks per chunk.
    metadata : dict
        Run description, stored with every chunk and the final log.
    on_chunk : callable, optional
        Called with each chunk (field -> array of ``flush_every`` ticks, the
        last one shorter) when it is complete, e.g. to summarise a run as it
        goes without keeping its ticks.
    """

    def __init__(self, folder: str | Path | None, flush_every: int = 1000,
                 metadata: dict[str, Any] | None = None,
                 on_chunk: Callable[[dict[str, NDArray[Any]]], None] | None = None) -> None:
        if flush_every < 1:
            raise ConfigError(f"flush_every must be >= 1, got {flush_every}")
        self.folder = None if folder is None else Path(folder)
        self.flush_every = int(flush_every)
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.on_chunk = on_chunk
        self._buffer: dict[str, list[Any]] = {}
        self._n_buffered = 0
        self._chunks: list[dict[str, NDArray[Any]]] = []          # only without a folder
        self._chunk_files: list[Path] = []
        self._columns: dict[str, tuple[np.dtype[Any], tuple[int, ...]]] = {}
        self._rows = 0
        self._committer: ThreadPoolExecutor | None = None
        self._commit: Future[None] | None = None
        self.log: SimulationLog
        self.closed = False
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            shutil.rmtree(self.folder / PARTS_DIR, ignore_errors=True)
            (self.folder / LOG_FILE).unlink(missing_ok=True)
            for stale in self.folder.glob(temporary_glob(LOG_FILE)):
                stale.unlink(missing_ok=True)

    def append(self, **fields: Any) -> None:
        """Add one tick; every tick must give the same fields.

        Parameters
        ----------
        **fields
            Field name -> this tick's value (a number or an array).
        """
        if self.closed:
            raise RunLogError("log writer is closed")
        if self._buffer and set(fields) != set(self._buffer):
            raise RunLogError(f"tick fields changed: {sorted(set(fields) ^ set(self._buffer))}")
        for key, value in fields.items():
            self._buffer.setdefault(key, []).append(value)
        self._n_buffered += 1
        if self._n_buffered >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Turn the buffered ticks into a chunk: written to a chunk file with a folder, kept without one."""
        if not self._n_buffered:
            return
        chunk = {key: np.asarray(values) for key, values in self._buffer.items()}
        self._write(chunk)
        self._buffer = {key: [] for key in self._buffer}
        self._n_buffered = 0

    def write_chunk(self, chunk: dict[str, NDArray[Any]]) -> None:
        """Add a block of ticks at once (field -> array, one row per tick), after the ticks appended so far.

        Parameters
        ----------
        chunk : dict of str to ndarray
            Every field of the log, with as many rows each; it becomes one
            chunk (and the writer keeps its arrays).
        """
        if self.closed:
            raise RunLogError("log writer is closed")
        self.flush()
        _ticks(chunk, Path("chunk"))
        self._write(chunk)

    def _write(self, chunk: dict[str, NDArray[Any]]) -> None:
        """Written to a chunk file with a folder, kept without one."""
        self._track_columns(chunk)
        if self.folder is not None:
            parts = self.folder / PARTS_DIR
            parts.mkdir(exist_ok=True)
            path = parts / f"part-{len(self._chunk_files):05d}.npz"
            # One chunk made durable at a time, the failure of the last raised here.
            self._finish_commit()
            temporary = temporary_name(path)
            try:
                with open(temporary, "xb") as handle:
                    # Stored, not compressed: deflating a crane chunk costs the loop about 45 us more per tick
                    # for 35 % less disk, and a chunk lasts only until log.npz is assembled.
                    _archive_into(handle, self.metadata, _npz_columns(chunk), zipfile.ZIP_STORED)
                os.replace(temporary, path)
            except BaseException:
                temporary.unlink(missing_ok=True)
                raise
            # Its fsyncs wait on the disk, not on the loop: a thread makes it durable while the run goes on.
            if self._committer is None:
                self._committer = ThreadPoolExecutor(1, thread_name_prefix="taut-log")
            self._commit = self._committer.submit(_make_durable, path)
            self._chunk_files.append(path)
        else:
            self._chunks.append(chunk)
        self._rows += len(next(iter(chunk.values())))
        if self.on_chunk is not None:
            self.on_chunk(chunk)

    def _finish_commit(self) -> None:
        """Wait for the chunk file being committed, if any; raise its failure."""
        commit, self._commit = self._commit, None
        if commit is not None:
            commit.result()

    def _track_columns(self, chunk: dict[str, NDArray[Any]]) -> None:
        """Each field's dtype over the chunks so far (e.g. the widest string) and its per-tick shape."""
        for key, value in chunk.items():
            if value.dtype.hasobject:
                raise RunLogError(f"field {key!r} holds Python objects ({value.dtype}); a log holds numbers and text")
            trailing = value.shape[1:]
            if key in self._columns:
                dtype, shape = self._columns[key]
                if shape != trailing:
                    raise RunLogError(f"field {key!r} changed shape per tick: {shape} -> {trailing}")
                self._columns[key] = (np.result_type(dtype, value.dtype), shape)
            else:
                self._columns[key] = (value.dtype, trailing)

    def close(self) -> SimulationLog:
        """Flush, assemble the whole log (``log.npz`` with a folder) and return it.

        With a folder ``log.npz`` is written from the chunk files one column at
        a time (memory: one chunk's column), renamed into place, and then the
        chunks are removed; the log returned reads its columns from it.
        """
        if self.closed:
            return self.log
        try:
            self.flush()
            self._finish_commit()
        finally:
            if self._committer is not None:
                self._committer.shutdown()
                self._committer = None
        if self.folder is None:
            arrays = ({key: np.concatenate([c[key] for c in self._chunks]) for key in self._chunks[0]}
                      if self._chunks else {})
            self.log = SimulationLog(arrays, self.metadata)
        else:
            path = self.folder / LOG_FILE
            columns = [(key, dtype, (self._rows, *trailing), _column_of(self._chunk_files, key))
                       for key, (dtype, trailing) in self._columns.items()]
            _write_archive(path, self.metadata, columns)
            shutil.rmtree(self.folder / PARTS_DIR, ignore_errors=True)
            fsync_folder(self.folder)
            self.log = _open_log_file(path)
        self.closed = True
        return self.log
