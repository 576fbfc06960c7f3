"""Per-tick record of a closed-loop run, written to disk as it goes.

A :class:`LogWriter` buffers ticks and writes every ``flush_every`` ticks one
chunk ``log.parts/part-NNNNN.npz``; :meth:`LogWriter.close` (call it in a
``finally`` block) writes the remaining ticks and assembles ``log.npz``.  A
run killed before ``close`` leaves its chunks, which :func:`load_log` reads
just as well.  Files hold plain arrays only (no pickles); the metadata is a
JSON string under the key ``metadata``.

Fields written by :mod:`taut.sim.closed_loop` (K ticks, n states, m wrench
rows, c cables): ``t`` (K,), ``x``, ``xdot``, ``x_d``, ``xdot_d``, ``xddot_d``
(K, n), ``wrench`` (K, m), ``sliding``, ``gains`` (K, m), ``disturbance_bound``
(K, n), ``tensions`` (K, c), ``status`` (K,) str, ``solve_time`` (K,) s (the back-end
call alone), ``allocation_time`` (K,) s (the whole allocation of the tick: problem
construction, back-end, verification, LP and fallback),
``wrench_residual`` (K,), ``m_interval`` (K, 2) and ``m`` (K,) (NaN unless
r = 1), ``psi_b`` (K,), ``psi_target`` (K,), and the allocation inputs
``alloc_W`` (K, m, c), ``alloc_w`` (K, m), ``alloc_term_a`` (K, c),
``alloc_term_b`` (K,), with ``rho``, ``t_min``, ``t_max`` in the metadata.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

LOG_FILE = "log.npz"
PARTS_DIR = "log.parts"


@dataclass
class SimulationLog:
    """Arrays of a run (one row per tick) and its metadata.

    Attributes
    ----------
    arrays : dict of str -> array
        Per-tick fields (see the module docstring).
    metadata : dict
        JSON-able run description: dof and cable names, controlled states,
        ``rho``, ``t_min``, ``t_max``, back-end, stop reason, config.
    """

    arrays: dict[str, NDArray[Any]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> NDArray[Any]:
        return self.arrays[key]

    def __contains__(self, key: str) -> bool:
        return key in self.arrays

    def __len__(self) -> int:
        return 0 if "t" not in self.arrays else int(self.arrays["t"].shape[0])

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (an ``.npz``) with the arrays and the metadata."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, metadata=np.array(json.dumps(self.metadata, default=_jsonable)), **self.arrays)
        return path


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    raise TypeError(f"not JSON-able: {type(value).__name__}")


def _read_npz(path: Path) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    with np.load(path, allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files if key != "metadata"}
        metadata = json.loads(str(data["metadata"])) if "metadata" in data.files else {}
    return arrays, metadata


def load_log(path: str | Path) -> SimulationLog:
    """Read a run's log: a ``log.npz``, or a run folder (``log.npz`` or, after a hard kill, its chunks).

    Raises
    ------
    FileNotFoundError
        If neither exists.
    """
    path = Path(path)
    if path.is_dir():
        if (path / LOG_FILE).is_file():
            path = path / LOG_FILE
        elif (path / PARTS_DIR).is_dir():
            parts = sorted((path / PARTS_DIR).glob("part-*.npz"))
            chunks = [_read_npz(part) for part in parts]
            metadata = chunks[-1][1] if chunks else {}
            arrays = {key: np.concatenate([c[0][key] for c in chunks]) for key in chunks[0][0]} if chunks else {}
            return SimulationLog(arrays, metadata)
        else:
            raise FileNotFoundError(f"{path}: no {LOG_FILE} and no {PARTS_DIR}/")
    arrays, metadata = _read_npz(path)
    return SimulationLog(arrays, metadata)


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
    """

    def __init__(self, folder: str | Path | None, flush_every: int = 1000,
                 metadata: dict[str, Any] | None = None) -> None:
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.folder = None if folder is None else Path(folder)
        self.flush_every = int(flush_every)
        self.metadata: dict[str, Any] = dict(metadata or {})
        self._buffer: dict[str, list[Any]] = {}
        self._chunks: list[dict[str, NDArray[Any]]] = []
        self._n_parts = 0
        self._n_buffered = 0
        self.closed = False
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            shutil.rmtree(self.folder / PARTS_DIR, ignore_errors=True)
            (self.folder / LOG_FILE).unlink(missing_ok=True)

    def append(self, **fields: Any) -> None:
        """Add one tick; every tick must give the same fields."""
        if self.closed:
            raise RuntimeError("log writer is closed")
        if self._buffer and set(fields) != set(self._buffer):
            raise ValueError(f"tick fields changed: {sorted(set(fields) ^ set(self._buffer))}")
        for key, value in fields.items():
            self._buffer.setdefault(key, []).append(value)
        self._n_buffered += 1
        if self._n_buffered >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Turn the buffered ticks into a chunk (and write it when there is a folder)."""
        if not self._n_buffered:
            return
        chunk = {key: np.asarray(values) for key, values in self._buffer.items()}
        self._chunks.append(chunk)
        if self.folder is not None:
            parts = self.folder / PARTS_DIR
            parts.mkdir(exist_ok=True)
            SimulationLog(chunk, self.metadata).save(parts / f"part-{self._n_parts:05d}.npz")
        self._n_parts += 1
        self._buffer = {key: [] for key in self._buffer}
        self._n_buffered = 0

    def close(self) -> SimulationLog:
        """Flush, assemble the whole log (written to ``log.npz`` with a folder) and return it."""
        if self.closed:
            return self.log
        self.flush()
        arrays = ({key: np.concatenate([c[key] for c in self._chunks]) for key in self._chunks[0]}
                  if self._chunks else {})
        self.log = SimulationLog(arrays, self.metadata)
        if self.folder is not None:
            self.log.save(self.folder / LOG_FILE)
            shutil.rmtree(self.folder / PARTS_DIR, ignore_errors=True)
        self.closed = True
        return self.log
