"""A sweep's chunks on a Dask cluster, each written to a Zarr store as it finishes.

Store layout (Zarr v3 group at ``path``):

- per case (dim ``case``, one storage chunk per work chunk, so no two tasks write the same
  object): ``status`` (int8, ``kernel`` codes), ``code``, ``t_end`` [s], ``settling_time``
  [s] (NaN: not settled), ``final`` (case, 6), ``metrics`` (case, N_METRICS), and each axis's
  values ``axis_NAME`` (``switch``: index into the axis list; ``poles``: (case, 3));
- ``done`` (dim ``chunk``, one storage object per chunk): 1 once the chunk's data are
  written; ``digest`` (chunk, 32): the SHA-256 of the chunk's data (:func:`chunk_digest`),
  written with the marker. A task writes its data first, then digest and marker, so a chunk
  is complete iff its marker is set and its data still match the digest: ``resume`` runs
  exactly the chunks without one or whose data no longer match (reported by name), none
  lost, none repeated;
- attributes: the :class:`~hsmc.analysis.sweep.SweepSpec` as JSON, its seed, the status
  names;
- the marker that makes the folder an hsmc store: the attribute ``hsmc`` of its
  ``zarr.json`` (:data:`STORE_FORMAT`). ``overwrite`` replaces only a folder that has it
  (or is empty) and holds nothing but the store's own entries: a user's folder is never
  deleted. ``PATH.hsmc-lock`` beside the store: held by the one process writing it
  (created exclusively; a second writer is refused while the first runs);
- Zarr writes each object to a temporary file beside it first
  (``NAME.<32 hex digits>.partial``), then renames it: a killed writer leaves them.
  ``resume`` removes those of the store's own entries (:func:`remove_partial_writes`).

Workers open the store by path: on a remote cluster it must be on storage they all see.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import socket
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..files import read_json
from ..sim.kernel import N_METRICS, STATUS_NAMES
from .sizes import check_disk, check_memory
from .sweep import OUTPUTS, SweepSpec, axis_shape, run_chunk, setup

#: The store attribute that marks a folder as an hsmc sweep store, and its value.
MARKER, STORE_FORMAT = "hsmc", {"format": "hsmc-sweep", "version": 1}
#: Suffix of the writer's lock file, beside the store (inside, Zarr would list it).
LOCK_SUFFIX = ".hsmc-lock"

#: ``scheduler`` value that runs the chunks in this process (numba threads), without Dask.
SERIAL = "serial"
#: Address prefixes of an existing scheduler.
ADDRESS_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://")
#: Seconds to wait for an existing scheduler.
CONNECT_TIMEOUT = 20


#: Dimension names of the per-case outputs.
DIMS = {"final": ("case", "state"), "metrics": ("case", "metric")}


#: Size bound [bytes] of a store's ``zarr.json`` (its spec lists every grid axis's values).
META_BYTES = 64_000_000


def store_entries(spec: SweepSpec) -> set[str]:
    """Names of the entries an hsmc store of ``spec`` holds at its top level."""
    names = {"zarr.json", "done", "digest", *OUTPUTS}
    return names | {f"axis_{name}" for name, _ in spec.axes}


def _is_hsmc_store(path: Path) -> bool:
    """The folder's ``zarr.json`` carries hsmc's marker (or, for a store written before the
    marker existed, a sweep's spec and status names). Read as JSON, never evaluated."""
    try:
        meta = read_json(path / "zarr.json", "sweep store metadata", META_BYTES)
    except ValueError:
        return False
    attrs = meta.get("attributes", {}) if isinstance(meta, dict) else {}
    if not isinstance(attrs, dict):
        return False
    marker = attrs.get(MARKER)
    if isinstance(marker, dict):
        return marker.get("format") == STORE_FORMAT["format"]
    return "spec" in attrs and "status_names" in attrs


def _clear_store(path: Path) -> None:
    """Delete an hsmc store's entries at ``path`` (never anything else)."""
    try:
        meta = read_json(path / "zarr.json", "sweep store metadata", META_BYTES)
        known = store_entries(SweepSpec.from_json(meta["attributes"]["spec"]))
    except (ValueError, KeyError, TypeError):
        known = {"zarr.json", "done", "digest", *OUTPUTS}
    entries = set(os.listdir(path))
    foreign = sorted(e for e in entries if e not in known and not e.startswith("axis_"))
    if foreign:
        raise ValueError(
            f"store {path} also holds {foreign}, which hsmc did not write; not replacing it "
            "(move them out, or choose another --out)"
        )
    for name in sorted(entries):
        target = path / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        else:
            target.unlink()


def check_new_store(path, overwrite: bool = False) -> None:
    """ValueError unless a store may be created at ``path``: nothing there, an empty folder,
    or (with ``overwrite``) an hsmc store holding only its own entries."""
    path = Path(path)
    if not path.exists():
        return
    if not path.is_dir():
        raise ValueError(f"{path} is a file, not a sweep store; choose another --out")
    if not any(path.iterdir()):
        return
    if not _is_hsmc_store(path):
        raise ValueError(
            f"{path} exists and is not an hsmc sweep store (its zarr.json has no hsmc "
            "marker): it is never replaced; choose another --out"
        )
    if not overwrite:
        raise ValueError(
            f"store {path} exists; pass resume=True (--resume) to continue it "
            "or overwrite=True (--overwrite) to start again"
        )


@contextmanager
def store_lock(path):
    """Hold the store's lock file while writing: a second writer gets a ValueError naming
    the holder. A lock left by a process of this host that no longer runs is taken over."""
    path = Path(path)
    lock = path.with_name(path.name + LOCK_SUFFIX)
    me = {"pid": os.getpid(), "host": socket.gethostname()}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                holder = read_json(lock, "sweep lock", 10_000)
            except ValueError:
                holder = {}
            holder = holder if isinstance(holder, dict) else {}
            if holder.get("host") == me["host"] and not _alive(holder.get("pid")):
                lock.unlink(missing_ok=True)  # its writer is gone: a stale lock
                continue
            raise ValueError(
                f"store {path} is being written by another sweep (process {holder.get('pid')} "
                f"on {holder.get('host')}, lock file {lock}); wait for it to finish, or remove "
                "the lock file if that process is gone"
            ) from None
        with os.fdopen(fd, "w") as fh:
            json.dump(me, fh)
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def create_store(path, spec: SweepSpec, overwrite: bool = False):
    """A new, empty store for ``spec`` at ``path``; refuses to replace one unless told, and
    never replaces a folder that is not an hsmc store (:func:`check_new_store`).

    The caller holds :func:`store_lock` when the folder already exists.
    """
    import zarr

    path = Path(path)
    check_new_store(path, overwrite)
    setup(spec)  # validate before writing anything
    check_disk(spec.n_cases, path, "sweep store")
    path.mkdir(parents=True, exist_ok=True)
    _clear_store(path)
    group = zarr.open_group(str(path), mode="a")
    _create_arrays(group, spec)
    group.attrs.update(
        {
            MARKER: STORE_FORMAT,
            "spec": spec.to_json(),
            "seed": spec.seed,
            "n_cases": spec.n_cases,
            "n_chunks": spec.n_chunks,
            "chunk": spec.chunk,
            "n_metrics": N_METRICS,
            "status_names": [STATUS_NAMES[i] for i in range(4)],
        }
    )
    return group


def _layout(spec: SweepSpec) -> dict:
    """Every array of a store of ``spec``: name -> (shape, chunks, dtype, fill, dims)."""
    n, m = spec.n_cases, spec.chunk
    out = {}
    for name, (trailing, dtype) in OUTPUTS.items():
        fill = np.nan if np.dtype(dtype).kind == "f" else -1
        out[name] = ((n, *trailing), (m, *trailing), dtype, fill, DIMS.get(name, ("case",)))
    for name, _ in spec.axes:
        trailing = axis_shape(spec, name)
        dtype, fill = (np.int64, -1) if name == "switch" else (np.float64, np.nan)
        dims = ("case",) + (("pole",) if trailing else ())
        out[f"axis_{name}"] = ((n, *trailing), (m, *trailing), dtype, fill, dims)
    out["done"] = ((spec.n_chunks,), (1,), np.uint8, 0, ("chunk",))
    out["digest"] = ((spec.n_chunks, 32), (1, 32), np.uint8, 0, ("chunk", "byte"))
    return out


def _create_arrays(group, spec: SweepSpec, names=None) -> None:
    """Create the arrays ``names`` (default all) of :func:`_layout`, empty (fill values)."""
    for name, (shape, chunks, dtype, fill, dims) in _layout(spec).items():
        if names is None or name in names:
            group.create_array(
                name,
                shape=shape,
                chunks=chunks,
                dtype=dtype,
                fill_value=fill,
                dimension_names=dims,
            )


def _missing_arrays(group, spec: SweepSpec) -> list[str]:
    """The arrays of :func:`_layout` the store lacks (removed by hand); ValueError for one
    of another shape than the spec's."""
    missing = []
    for name, (shape, *_) in _layout(spec).items():
        try:  # by name: listing the group's members would trip over the marker and lock files
            arr = group[name]
        except KeyError:
            missing.append(name)
            continue
        if tuple(arr.shape) != tuple(shape):
            raise ValueError(
                f"the sweep store holds {name} of shape {tuple(arr.shape)}, not "
                f"{tuple(shape)} as its sweep needs; start again with --overwrite"
            )
    return missing


def open_store(path, spec: SweepSpec | None = None):
    """An existing store (for ``resume``), checked against ``spec`` when given."""
    import zarr

    if not Path(path).exists():
        raise ValueError(f"no sweep store at {path} to resume")
    if not Path(path).is_dir() or not _is_hsmc_store(Path(path)):
        raise ValueError(f"{path} is not an hsmc sweep store (its zarr.json has no hsmc marker)")
    group = zarr.open_group(str(path), mode="r+")
    stored = group.attrs.get("spec")
    if stored is None:
        raise ValueError(f"{path} is not a sweep store (no spec attribute)")
    if spec is not None and stored != spec.to_json():
        old, new = SweepSpec.from_json(stored).__dict__, spec.__dict__
        diff = {k: (old[k], new[k]) for k in new if old.get(k) != new[k]}
        raise ValueError(f"store {path} holds another sweep; differing (stored, given): {diff}")
    return group


#: Zarr's name for an object being written (``zarr.storage.LocalStore``: the object's path
#: with the suffix ``.<uuid4 hex>.partial``, renamed to the object once written).
_PARTIAL_WRITE = re.compile(r"\.[0-9a-f]{32}\.partial")


def remove_partial_writes(path, spec: SweepSpec) -> list[str]:
    """Remove the temporary files of Zarr's unfinished writes that a killed writer left in
    the store at ``path`` (held by this process: :func:`store_lock`) and return their paths
    relative to it: only files named as Zarr names them (:data:`_PARTIAL_WRITE`) inside
    the store's own entries, or beside its top-level ones (``zarr.json``: ``zarr.<hex>
    .partial``). Anything else in the folder stays."""
    path = Path(path)
    entries = store_entries(spec)
    stems = {Path(e).stem for e in entries}
    removed = []
    for root, _, files in os.walk(path):
        rel = Path(root).relative_to(path)
        for name in files:
            m = _PARTIAL_WRITE.search(name)
            if m is None or m.end() != len(name):
                continue
            inside = rel.parts and rel.parts[0] in entries
            if inside or (not rel.parts and name[: m.start()] in stems):
                (Path(root) / name).unlink(missing_ok=True)
                removed.append(str(rel / name))
    return sorted(removed)


def repair_store(group, spec: SweepSpec) -> list[str]:
    """Make the arrays a store lacks (removed by hand) again, empty, and return their
    names: the chunks they held then fail their digests (:func:`verify_chunks`) and are
    recomputed; a missing ``done`` or ``digest`` marks every chunk to run."""
    missing = _missing_arrays(group, spec)
    _create_arrays(group, spec, missing)
    return missing


def _chunk_arrays(spec: SweepSpec) -> list[str]:
    """The per-case arrays of a store, in the order the digest hashes them."""
    return [*OUTPUTS, *(f"axis_{name}" for name, _ in spec.axes)]


def chunk_digest(spec: SweepSpec, arrays: dict) -> np.ndarray:
    """SHA-256 (32 uint8) of one chunk's data: each array of :func:`_chunk_arrays` in order,
    as little-endian bytes of its stored dtype with its shape."""
    h = hashlib.sha256()
    for name in _chunk_arrays(spec):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes())
    return np.frombuffer(h.digest(), dtype=np.uint8)


def write_chunk(group, spec: SweepSpec, c: int, out: dict) -> None:
    """Write chunk ``c``'s results, then its digest and completion marker (in that order)."""
    a, b = spec.chunk_range(c)
    stored = {}
    for name in OUTPUTS:
        group[name][a:b] = out[name]
        stored[name] = np.asarray(out[name], dtype=group[name].dtype)
    for name, values in out["values"].items():
        group[f"axis_{name}"][a:b] = values
        stored[f"axis_{name}"] = np.asarray(values, dtype=group[f"axis_{name}"].dtype)
    group["digest"][c] = chunk_digest(spec, stored)
    group["done"][c] = 1


def verify_chunks(group, spec: SweepSpec) -> tuple[list[int], dict]:
    """Re-read every chunk marked done and compare it with its digest.

    Returns
    -------
    good : list of int
        Chunks marked done whose data match.
    damaged : dict
        ``chunk -> reason`` for chunks marked done whose data are missing or differ.
    """
    done = group["done"][:]
    try:  # by name: listing the group's members would trip over the marker and lock files
        digests = group["digest"][:]
    except KeyError:
        digests = None
    good, damaged = [], {}
    for c in (int(c) for c in np.flatnonzero(done)):
        a, b = spec.chunk_range(c)
        try:
            arrays = {name: group[name][a:b] for name in _chunk_arrays(spec)}
        except Exception as e:  # an unreadable object is damage, reported, not a crash
            damaged[c] = f"unreadable: {e}"
            continue
        if digests is None:
            damaged[c] = "no digest stored (a store written before digests)"
        elif not np.array_equal(chunk_digest(spec, arrays), digests[c]):
            damaged[c] = "data do not match the digest written with its completion marker"
        else:
            good.append(c)
    return good, damaged


def chunk_name(spec: SweepSpec, c: int) -> str:
    a, b = spec.chunk_range(c)
    return f"chunk {c} (cases {a}..{b - 1})"


def chunk_task(spec_json: str, path: str, c: int) -> tuple[int, int]:
    """Run and store one chunk (a Dask task; single-threaded in its worker).

    Returns ``(chunk, n_cases)``.
    """
    import zarr

    spec = SweepSpec.from_json(spec_json)
    out = run_chunk(spec, c, parallel=False)
    write_chunk(zarr.open_group(path, mode="r+"), spec, c, out)
    return c, len(out["status"])


def pending_chunks(group, spec: SweepSpec | None = None) -> list[int]:
    """Chunks to run: those whose completion marker is not set and, given ``spec``, those
    marked done whose data fail :func:`verify_chunks`."""
    todo = {int(c) for c in np.flatnonzero(group["done"][:] == 0)}
    if spec is not None:
        todo |= set(verify_chunks(group, spec)[1])
    return sorted(todo)


def run_sweep(
    spec: SweepSpec,
    path,
    *,
    scheduler: str | None = None,
    n_workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress=None,
) -> dict:
    """Run every pending chunk of ``spec`` and stream each into the store at ``path``.

    Parameters
    ----------
    spec : SweepSpec
    path : str or Path
        Zarr store (a directory).
    scheduler : str, optional
        ``None``: a ``dask.distributed.LocalCluster`` of processes on this machine's cores
        (one thread each); ``"tcp://HOST:PORT"``: an existing scheduler; ``"serial"``: in
        this process, without Dask.
    n_workers : int, optional
        Workers of the local cluster (default: the number of cores).
    resume : bool
        Continue the store at ``path`` (it must hold the same spec): chunks already marked
        done are skipped.
    overwrite : bool
        Replace an existing store.
    progress : callable, optional
        ``progress(n_cases_done)``, including the cases of chunks done before a resume.

    Returns
    -------
    dict
        ``path``, ``n_cases``, ``n_chunks``, ``chunks_run``, ``chunks_skipped``, and the
        summary of :func:`summarize`.
    """
    if n_workers is not None and not (isinstance(n_workers, int) and n_workers >= 1):
        raise ValueError(f"n_workers must be a positive integer, got {n_workers!r}")
    if scheduler not in (None, SERIAL) and not str(scheduler).startswith(ADDRESS_SCHEMES):
        raise ValueError(
            f"scheduler {scheduler!r}: give tcp://HOST:PORT, 'serial', or nothing "
            "for a local cluster"
        )
    check_memory(spec.chunk, "sweep chunk")
    check_memory(spec.n_cases, "sweep summary", bytes_per_case=64)
    path = Path(path)
    if resume:
        open_store(path, spec)  # refuse another sweep's store before taking its lock
    else:
        check_new_store(path, overwrite)
        setup(spec)  # validated before anything is written
    existed = path.exists()
    if not existed:
        path.mkdir(parents=True)
    try:
        with store_lock(path):
            return _run_locked(spec, path, scheduler, n_workers, resume, overwrite, progress)
    except BaseException:
        if not resume:
            _remove_if_unfinished(path, spec, remove_folder=not existed)
        raise


def _remove_if_unfinished(path: Path, spec: SweepSpec, remove_folder: bool) -> None:
    """A store this call created and that holds no finished chunk is removed again (its
    entries; the folder too when this call made it), so a corrected rerun is not refused;
    one with finished chunks stays for ``--resume``."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
        if np.any(group["done"][:]):
            return
    except Exception:  # noqa: S110  (no readable store: nothing of value to keep)
        pass
    if not path.is_dir() or not set(os.listdir(path)) <= store_entries(spec):
        return
    if remove_folder:
        shutil.rmtree(path)
    else:
        _clear_store(path)


def _run_locked(spec, path, scheduler, n_workers, resume, overwrite, progress):
    group = open_store(path, spec) if resume else create_store(path, spec, overwrite)
    recreated = repair_store(group, spec) if resume else []
    leftovers = remove_partial_writes(path, spec) if resume else []
    done_marked = {int(c) for c in np.flatnonzero(group["done"][:])}
    _, damaged = verify_chunks(group, spec) if resume else ([], {})
    for c in damaged:
        group["done"][c] = 0  # recomputed below
    todo = pending_chunks(group)
    sizes = {c: spec.chunk_range(c)[1] - spec.chunk_range(c)[0] for c in range(spec.n_chunks)}
    done_cases = sum(sizes.values()) - sum(sizes[c] for c in todo)
    if progress:
        progress(done_cases)
    text = str(path)
    if scheduler == SERIAL:
        for c in todo:
            write_chunk(group, spec, c, run_chunk(spec, c, parallel=True))
            done_cases += sizes[c]
            if progress:
                progress(done_cases)
    elif todo:
        _run_dask(spec, text, todo, scheduler, n_workers, sizes, done_cases, progress)
    return {
        "path": text,
        "n_cases": spec.n_cases,
        "n_chunks": spec.n_chunks,
        "chunks_run": len(todo),
        "chunks_skipped": spec.n_chunks - len(todo),
        "damaged_recomputed": [chunk_name(spec, c) + f": {why}" for c, why in damaged.items()],
        "resumed_from_chunks": len(done_marked - set(damaged)) if resume else 0,
        "recreated_arrays": recreated,
        "partial_writes_removed": len(leftovers),
        **summarize(text),
    }


def connect(scheduler: str):
    """A ``dask.distributed.Client`` of the running scheduler at ``scheduler``
    (``tcp://HOST:PORT``, :data:`ADDRESS_SCHEMES`), or RuntimeError saying why not: nothing
    answered within :data:`CONNECT_TIMEOUT` s, or what answered is not a Dask scheduler."""
    # here, not at the top: Dask is the [dask] extra, and the event loop and thread only
    # serve its handshake (this module is imported by every tune and sweep)
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from dask.distributed import Client
    from distributed.comm import connect as open_comm

    async def handshake():
        comm = await open_comm(scheduler, timeout=CONNECT_TIMEOUT)
        await comm.close()

    try:
        # Dask's handshake on a connection of its own first: a Client whose start fails
        # there is left half made (its __del__ waits 40 s at exit, and dask's default
        # scheduler stays set to it: xarray's next write refused to run)
        # (in a thread of its own: the caller's thread may run an event loop, a notebook's)
        with ThreadPoolExecutor(1) as pool:
            pool.submit(asyncio.run, handshake()).result()
        return Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise RuntimeError(
            f"cannot reach the Dask scheduler at {scheduler} within {CONNECT_TIMEOUT} s: {e}"
        ) from e
    except Exception as e:  # noqa: BLE001
        # another server's reply read as Dask's frames: a length of exabytes (numpy's
        # MemoryError), a failed decode...
        how = (
            "its first bytes read as a message too large to allocate"
            if isinstance(e, MemoryError)
            else f"{type(e).__name__}: {str(e)[:200]}"
        )
        raise RuntimeError(
            f"what answers at {scheduler} is not a Dask scheduler: its reply is not Dask's "
            f"protocol ({how})"
        ) from e


def _run_dask(spec, path, todo, scheduler, n_workers, sizes, done_cases, progress):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        workers = n_workers or os.cpu_count() or 1
        # silence_logs: the nannies' shutdown warnings (a worker killed after its grace
        # period at exit) are not the user's business; a failed chunk raises through its
        # future all the same
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR,
        )  # fmt: skip
        client = Client(cluster)
    else:
        client = connect(scheduler)
    try:
        text = spec.to_json()
        futures = [client.submit(chunk_task, text, path, c, pure=False) for c in todo]
        for fut in as_completed(futures, loop=client.loop):  # the client may not be the default
            try:
                c, _ = fut.result()
            except Exception as e:
                raise RuntimeError(f"a sweep chunk failed on the cluster: {e}") from e
            done_cases += sizes[c]
            if progress:
                progress(done_cases)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def summarize(path) -> dict:
    """Counts per status over the completed chunks whose data match their digests, converged
    fraction and its 95% Wilson interval, seed, completeness, and the damaged chunks (marked
    done, data missing or changed: not counted) by name."""
    import zarr

    from .stats import wilson_interval

    group = zarr.open_group(str(path), mode="r")
    spec = SweepSpec.from_json(group.attrs["spec"])
    good, damaged = verify_chunks(group, spec)
    status = group["status"][:]
    mask = np.zeros(status.shape, dtype=bool)
    for c in good:
        a, b = spec.chunk_range(c)
        mask[a:b] = True
    st = status[mask]
    counts = {STATUS_NAMES[i]: int(np.sum(st == i)) for i in range(4)}
    out = {
        "seed": spec.seed,
        "complete": len(good) == spec.n_chunks,
        "cases_done": int(mask.sum()),
        "counts": counts,
        "damaged": [chunk_name(spec, c) + f": {why}" for c, why in damaged.items()],
    }
    if st.size:
        k = counts["converged"]
        out["converged_fraction"] = k / st.size
        out["wilson95"] = list(wilson_interval(k, int(st.size)))
        out["by_axis"] = _marginals(group, spec, mask, st == 1)
    return out


def _marginals(group, spec, mask, converged, bins: int = 5) -> dict:
    """Converged fraction per value of each grid axis (per equal-width bin of a Monte-Carlo
    axis): ``name -> [[value or bin centre, fraction, n], ...]``."""
    out = {}
    for name, values in spec.axes:
        v = group[f"axis_{name}"][:][mask]
        if name == "poles":  # one entry per triple: its index in the axis list
            keys = [str(p) for p in values]
            idx = np.array([values.index(list(r)) for r in v.tolist()])
        elif name == "switch":
            keys, idx = list(values), v.astype(int)
        elif spec.samples:
            edges = np.linspace(values[0], values[1], bins + 1)
            keys = [float(0.5 * (a + b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
            idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, bins - 1)
        else:  # v holds the axis's own values: find each one's position (list may be unsorted)
            keys, arr = list(values), np.asarray(values, float)
            order = np.argsort(arr, kind="stable")
            idx = order[np.clip(np.searchsorted(arr[order], v), 0, len(arr) - 1)]
        rows = []
        for j, key in enumerate(keys):
            sel = idx == j
            n = int(sel.sum())
            rows.append([key, float(converged[sel].mean()) if n else None, n])
        out[name] = rows
    return out


def load(path):
    """A store as an ``xarray.Dataset`` (dims ``case``, ``chunk`` ...), spec in attrs."""
    import xarray as xr

    return xr.open_zarr(str(path), consolidated=False)
