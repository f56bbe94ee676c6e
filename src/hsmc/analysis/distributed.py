"""A sweep's chunks on a Dask cluster, each written to a Zarr store as it finishes.

Store layout (Zarr v3 group at ``path``):

- per case (dim ``case``, one storage chunk per work chunk, so no two tasks write the same
  object): ``status`` (int8, ``kernel`` codes), ``code``, ``t_end`` [s], ``settling_time``
  [s] (NaN: not settled), ``final`` (case, 6), ``metrics`` (case, N_METRICS), and each axis's
  values ``axis_NAME`` (``switch``: index into the axis list; ``poles``: (case, 3));
- ``done`` (dim ``chunk``, one storage object per chunk): 1 once the chunk's data are
  written. A task writes its data first, then its marker, so a chunk is complete iff its
  marker is set: ``resume`` runs exactly the chunks without one (none lost, none repeated);
- attributes: the :class:`~hsmc.analysis.sweep.SweepSpec` as JSON, its seed, the status
  names.

Workers open the store by path: on a remote cluster it must be on storage they all see.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..sim.kernel import N_METRICS, STATUS_NAMES
from .sweep import OUTPUTS, SweepSpec, axis_shape, run_chunk, setup

#: ``scheduler`` value that runs the chunks in this process (numba threads), without Dask.
SERIAL = "serial"
#: Address prefixes of an existing scheduler.
ADDRESS_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://")
#: Seconds to wait for an existing scheduler.
CONNECT_TIMEOUT = 20


#: Dimension names of the per-case outputs.
DIMS = {"final": ("case", "state"), "metrics": ("case", "metric")}


def create_store(path, spec: SweepSpec, overwrite: bool = False):
    """A new, empty store for ``spec`` at ``path``; refuses to replace one unless told."""
    import zarr

    path = Path(path)
    if path.exists() and not overwrite:
        raise ValueError(
            f"store {path} exists; pass resume=True (--resume) to continue it "
            "or overwrite=True (--overwrite) to start again"
        )
    setup(spec)  # validate before writing anything
    group = zarr.open_group(str(path), mode="w")
    n, m = spec.n_cases, spec.chunk
    for name, (trailing, dtype) in OUTPUTS.items():
        fill = np.nan if np.dtype(dtype).kind == "f" else -1
        group.create_array(
            name,
            shape=(n, *trailing),
            chunks=(m, *trailing),
            dtype=dtype,
            fill_value=fill,
            dimension_names=DIMS.get(name, ("case",)),
        )
    for name, _ in spec.axes:
        trailing = axis_shape(spec, name)
        dtype = np.int64 if name == "switch" else np.float64
        fill = -1 if name == "switch" else np.nan
        group.create_array(
            f"axis_{name}",
            shape=(n, *trailing),
            chunks=(m, *trailing),
            dtype=dtype,
            fill_value=fill,
            dimension_names=("case",) + (("pole",) if trailing else ()),
        )
    group.create_array(
        "done",
        shape=(spec.n_chunks,),
        chunks=(1,),
        dtype=np.uint8,
        fill_value=0,
        dimension_names=("chunk",),
    )
    group.attrs.update(
        {
            "spec": spec.to_json(),
            "seed": spec.seed,
            "n_cases": n,
            "n_chunks": spec.n_chunks,
            "chunk": m,
            "n_metrics": N_METRICS,
            "status_names": [STATUS_NAMES[i] for i in range(4)],
        }
    )
    return group


def open_store(path, spec: SweepSpec | None = None):
    """An existing store (for ``resume``), checked against ``spec`` when given."""
    import zarr

    if not Path(path).exists():
        raise ValueError(f"no sweep store at {path} to resume")
    group = zarr.open_group(str(path), mode="r+")
    stored = group.attrs.get("spec")
    if stored is None:
        raise ValueError(f"{path} is not a sweep store (no spec attribute)")
    if spec is not None and stored != spec.to_json():
        old, new = SweepSpec.from_json(stored).__dict__, spec.__dict__
        diff = {k: (old[k], new[k]) for k in new if old.get(k) != new[k]}
        raise ValueError(f"store {path} holds another sweep; differing (stored, given): {diff}")
    return group


def write_chunk(group, spec: SweepSpec, c: int, out: dict) -> None:
    """Write chunk ``c``'s results, then its completion marker (in that order)."""
    a, b = spec.chunk_range(c)
    for name in OUTPUTS:
        group[name][a:b] = out[name]
    for name, values in out["values"].items():
        group[f"axis_{name}"][a:b] = values
    group["done"][c] = 1


def chunk_task(spec_json: str, path: str, c: int) -> tuple[int, int]:
    """Run and store one chunk (a Dask task; single-threaded in its worker).

    Returns ``(chunk, n_cases)``.
    """
    import zarr

    spec = SweepSpec.from_json(spec_json)
    out = run_chunk(spec, c, parallel=False)
    write_chunk(zarr.open_group(path, mode="r+"), spec, c, out)
    return c, len(out["status"])


def pending_chunks(group) -> list[int]:
    """Chunks whose completion marker is not set."""
    return [int(c) for c in np.flatnonzero(group["done"][:] == 0)]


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
    group = open_store(path, spec) if resume else create_store(path, spec, overwrite)
    todo = pending_chunks(group)
    sizes = {c: spec.chunk_range(c)[1] - spec.chunk_range(c)[0] for c in range(spec.n_chunks)}
    done_cases = sum(sizes.values()) - sum(sizes[c] for c in todo)
    if progress:
        progress(done_cases)
    path = str(path)
    if scheduler == SERIAL:
        for c in todo:
            write_chunk(group, spec, c, run_chunk(spec, c, parallel=True))
            done_cases += sizes[c]
            if progress:
                progress(done_cases)
    elif todo:
        _run_dask(spec, path, todo, scheduler, n_workers, sizes, done_cases, progress)
    return {
        "path": path,
        "n_cases": spec.n_cases,
        "n_chunks": spec.n_chunks,
        "chunks_run": len(todo),
        "chunks_skipped": spec.n_chunks - len(todo),
        **summarize(path),
    }


def _run_dask(spec, path, todo, scheduler, n_workers, sizes, done_cases, progress):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        workers = n_workers or os.cpu_count() or 1
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as e:
            raise RuntimeError(
                f"cannot reach the Dask scheduler at {scheduler} within {CONNECT_TIMEOUT} s: {e}"
            ) from e
    try:
        text = spec.to_json()
        futures = [client.submit(chunk_task, text, path, c, pure=False) for c in todo]
        for fut in as_completed(futures):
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
    """Counts per status over the completed chunks, converged fraction and its 95% Wilson
    interval, seed and completeness of a store."""
    import zarr

    from .stats import wilson_interval

    group = zarr.open_group(str(path), mode="r")
    done = group["done"][:]
    status = group["status"][:]
    spec = SweepSpec.from_json(group.attrs["spec"])
    mask = np.zeros(status.shape, dtype=bool)
    for c in np.flatnonzero(done):
        a, b = spec.chunk_range(int(c))
        mask[a:b] = True
    st = status[mask]
    counts = {STATUS_NAMES[i]: int(np.sum(st == i)) for i in range(4)}
    out = {
        "seed": spec.seed,
        "complete": bool(np.all(done == 1)),
        "cases_done": int(mask.sum()),
        "counts": counts,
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
