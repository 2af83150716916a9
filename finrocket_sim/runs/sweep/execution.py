"""Running a sweep: chunks on this machine's batch engine or on a Dask cluster, written as
they finish, so an interrupted sweep resumes without redoing a finished chunk.

Layout of a sweep's output folder::

    chunks/chunk_000000.npz ...   one per finished chunk (atomic: written, then renamed)
    results.csv                   one row per run: index, sampled values, metrics
    summary.json                  statistics per metric, counts, wall time, rates
    manifest.json                 the sweep's identity (file hash, runs, chunk size)

Scheduling is Dask's (`distributed.Client`): with an address, a running cluster; with
``workers`` an embedded `LocalCluster`; with neither, the local batch engine on all cores
(no cluster start-up: on one machine it is the faster path, see benchmarks/bench_sweep.py),
its chunks side by side in forked worker processes. Chunks are pure functions of (sweep,
scenario, run indices): a chunk lost with a worker is retried by the scheduler and gives
the same bytes.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing as mp
import multiprocessing.connection
import os
import pickle
import re
import signal
import sys
import threading
import time
import zipfile
import zlib
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import CheckFailed, UserError
from finrocket_sim.runs.sweep.chunk import metric_columns, run_chunk
from finrocket_sim.runs.sweep.closed_loop import targets_summary
from finrocket_sim.runs.sweep.spec import Sweep

ProgressFn = Callable[[int, int, float], None]  # (runs done, runs total, seconds elapsed)
#: local chunks side by side run in forked worker processes (else threads); fork is not safe
#: on macOS. benchmarks/bench_sweep.py turns it off to time threads beside processes.
WORKER_PROCESSES = sys.platform.startswith("linux")
_MANIFEST_KEYS = ("digest", "runs", "chunk", "seed")


def _cpus() -> int:
    """The CPUs this process may run on (its affinity, where the platform tells)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def chunk_ranges(sweep: Sweep) -> list[np.ndarray]:
    """Run indices of each chunk, in order."""
    return [np.arange(s, min(s + sweep.chunk, sweep.runs))
            for s in range(0, sweep.runs, sweep.chunk)]


def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk_{k:06d}.npz"


def _write_chunk(out: Path, k: int, res: dict) -> None:
    path = _chunk_path(out, k)
    tmp = path.with_suffix(".tmp.npz")
    arrays = {k2: v for k2, v in res.items() if v is not None}
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _read_chunk(out: Path, k: int) -> dict:
    with np.load(_chunk_path(out, k)) as z:
        return {name: z[name] for name in z.files}


def _manifest(sweep: Sweep) -> dict:
    return {"sweep": sweep.name, "source": sweep.source, "digest": sweep.digest,
            "runs": sweep.runs, "chunk": sweep.chunk, "seed": sweep.seed}


def prepare_out(sweep: Sweep, out: Path, *, resume: bool) -> set[int]:
    """Create (or, resuming, check) the output folder; the chunks already finished.

    Finished chunks are never dropped unasked: beside a manifest that cannot be read, or
    with --resume and no manifest, they cannot be checked to be this sweep's, and the
    folder is refused (one line naming the file and the fix). Resuming, every finished
    chunk is checked before it is used (`_check_resume`).
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    man = out / "manifest.json"
    names = [p for p in (out / "chunks").glob("chunk_*.npz")
             if not p.name.endswith(".tmp.npz")]
    old, problem = _read_manifest(man) if man.is_file() else (None, None)
    if problem is not None and names:
        raise UserError(f"{man}: {problem}; the {len(names)} finished chunk(s) beside it "
                        "cannot be checked to be this sweep's: remove it to run the sweep "
                        "anew in that folder (its chunks are then removed), or choose an "
                        "empty --out folder")
    if old is None and names and resume:
        raise UserError(f"{man}: is missing, so the {len(names)} finished chunk(s) beside it "
                        "cannot be checked to be this sweep's: run without --resume to run "
                        "the sweep anew in that folder (its chunks are then removed), or "
                        "choose an empty --out folder")
    if old is not None and (names or resume):
        same = all(old.get(k) == _manifest(sweep)[k] for k in _MANIFEST_KEYS)
        if not resume:
            raise UserError(f"{out}: holds chunks of an earlier sweep; use --resume to finish "
                            "it or choose an empty --out folder")
        if not same:
            raise UserError(f"{out}: the chunks there are of another sweep (file, runs, chunk "
                            "or seed differ); choose another --out folder")
        return _check_resume(sweep, out, names)
    for p in (out / "chunks").glob("chunk_*"):
        p.unlink()
    jsonio.write_json(man, _manifest(sweep))
    return set()


def _read_manifest(man: Path) -> tuple[dict | None, str | None]:
    """(the manifest, None), or (None, what is wrong with it)."""
    try:
        old = jsonio.read_json(man)
    except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
        return None, f"is not a readable sweep manifest ({' '.join(str(exc).split())})"
    if not isinstance(old, dict) or not all(k in old for k in _MANIFEST_KEYS):
        return None, (f"is not a sweep manifest (a JSON mapping of {', '.join(_MANIFEST_KEYS)},"
                      " as a sweep writes it)")
    return old, None


#: what reading a damaged .npz file raises (a cut zip, a cut member, a wrong header)
_BAD_CHUNK = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)


def _check_resume(sweep: Sweep, out: Path, names: list[Path]) -> set[int]:
    """The indices of the finished chunks, each checked to be what this sweep writes for
    it: its name, its arrays and their shapes, its run indices. One line naming the first
    file that is not."""
    chunks = chunk_ranges(sweep)
    ncol, nmet = len(sweep.columns()), len(metric_columns(sweep))
    done = set()
    for path in sorted(names):
        fix = ("remove it (the sweep runs that chunk again) or choose an empty --out folder")
        m = re.fullmatch(r"chunk_(\d{6})\.npz", path.name)
        if m is None or int(m.group(1)) >= len(chunks):
            raise UserError(f"{path}: is not a chunk of this sweep (its chunks are "
                            f"chunk_000000.npz to chunk_{len(chunks) - 1:06d}.npz); {fix}")
        k = int(m.group(1))
        runs = chunks[k]
        shapes = {"runs": (runs.size,), "samples": (runs.size, ncol),
                  "metrics": (runs.size, nmet), "diverged": (runs.size,)}
        try:
            with np.load(path) as z:
                missing = [a for a in (*shapes, *(("trajectories",) if sweep.keep ==
                                                   "trajectories" else ())) if a not in z.files]
                if missing:
                    raise UserError(f"{path}: is not a finished chunk of this sweep (no "
                                    f"'{missing[0]}' array); {fix}")
                for name, shape in shapes.items():
                    if z[name].shape != shape:
                        raise UserError(f"{path}: is not a finished chunk of this sweep "
                                        f"('{name}' has shape {z[name].shape}, not {shape}); "
                                        f"{fix}")
                if not np.array_equal(z["runs"], runs):
                    raise UserError(f"{path}: holds other runs than chunk {k} of this sweep "
                                    f"(runs {runs[0]} to {runs[-1]}); {fix}")
                if sweep.keep == "trajectories" and z["trajectories"].shape[0] != runs.size:
                    raise UserError(f"{path}: is not a finished chunk of this sweep (its "
                                    f"trajectories are of {z['trajectories'].shape[0]} runs, "
                                    f"not {runs.size}); {fix}")
        except _BAD_CHUNK as exc:
            raise UserError(f"{path}: is not a readable chunk ({type(exc).__name__}: "
                            f"{' '.join(str(exc).split())[:80]}); {fix}") from None
        done.add(k)
    return done


def execute(sweep: Sweep, scenario, out: Path, *, scheduler: str | None = None,
            workers: int | None = None, nthread: int = 0, resume: bool = False,
            progress: ProgressFn | None = None) -> dict:
    """Run every unfinished chunk, writing each as it arrives; then assemble the results.

    Returns the summary (also written to summary.json).
    """
    out = Path(out)
    chunks = chunk_ranges(sweep)
    done = prepare_out(sweep, out, resume=resume)
    todo = [k for k in range(len(chunks)) if k not in done]
    total = sweep.runs
    finished = sum(chunks[k].size for k in done)
    t0 = time.perf_counter()
    steps = 0

    def arrived(k: int, res: dict) -> None:
        nonlocal finished, steps
        _write_chunk(out, k, res)
        finished += chunks[k].size
        steps += int(res["steps"])
        if progress is not None:
            progress(finished, total, time.perf_counter() - t0)

    if progress is not None:  # where it starts (a resumed sweep: its chunks done)
        progress(finished, total, 0.0)
    if scheduler is None and workers is None:
        where = _run_local(sweep, scenario, chunks, todo, arrived, nthread or _cpus())
    else:
        where = _run_dask(sweep, scenario, chunks, todo, arrived, scheduler, workers)
    wall = time.perf_counter() - t0
    summary = assemble(sweep, out)
    summary.update(wall_s=wall, where=where, chunks_run=len(todo),
                   chunks_resumed=len(done),
                   runs_per_s=(sum(chunks[k].size for k in todo) / wall) if wall > 0 else None,
                   steps_per_s=steps / wall if wall > 0 else None)
    jsonio.write_json(out / "summary.json", summary)
    return summary


def _run_local(sweep, scenario, chunks, todo, arrived, threads: int) -> str:
    """Chunks on this machine: up to `threads` at once, written in the order they finish.
    Chunks side by side do not wait for each other at every sample, as one batch's threads
    do. Each runs in a forked worker process where that is safe (Linux, and no other thread
    in this process that could hold a lock across the fork): threads of one process would
    take turns at the interpreter lock for the per-sample Python of a closed loop
    (processes measured faster, benchmarks/bench_sweep.py); otherwise in a thread."""
    lanes = max(1, min(threads, len(todo)))
    per = max(1, threads // lanes)  # engine threads of each chunk
    if lanes == 1:
        for k in todo:
            arrived(k, run_chunk(sweep, scenario, chunks[k], nthread=threads))
        return f"local batch engine (1 chunk at a time, {threads} thread(s))"
    jobs = [(sweep, scenario, chunks[k], k, per) for k in todo]
    if WORKER_PROCESSES and threading.active_count() == 1:
        _run_forked(jobs, lanes, arrived)
        return f"local batch engine ({lanes} worker processes, {per} thread(s) each)"
    pool = ThreadPoolExecutor(lanes)
    try:
        futures = [pool.submit(_chunk_job, job) for job in jobs]
        for fut in as_completed(futures):
            arrived(*fut.result())
    finally:  # interrupted: started chunks finish unwritten, the others never start
        pool.shutdown(wait=True, cancel_futures=True)
    return f"local batch engine ({lanes} chunks at a time, {per} thread(s) each)"


def _chunk_job(job) -> tuple[int, dict]:
    sweep, scenario, runs, k, nthread = job
    return k, run_chunk(sweep, scenario, runs, nthread=nthread)


_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _run_forked(jobs: list, lanes: int, arrived) -> None:
    """The jobs in up to `lanes` forked processes at once, one process a chunk, each result
    back through a pipe. A process that ends without its result (killed, crashed) fails
    the sweep with a line naming its chunk; on any exit from here, interrupts included,
    the running processes are ended and reaped."""
    # the engine, imported once here: each worker would import it again (0.15 s), and
    # mujoco's import starts a GLFW probe process that an interrupt leaves printing a
    # traceback
    import mujoco  # noqa: F401

    ctx = mp.get_context("fork")
    todo = list(jobs)
    running: dict = {}  # result pipe -> (process, chunk)
    try:
        while todo or running:
            while todo and len(running) < lanes:
                job = todo.pop(0)
                recv, send = ctx.Pipe(duplex=False)
                # signals wait until the child has its own handlers (_chunk_to_pipe)
                signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
                try:
                    proc = ctx.Process(target=_chunk_to_pipe, args=(job, send, os.getpid()),
                                       daemon=True)
                    proc.start()
                finally:
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
                send.close()  # the child's end: EOF here once the child is gone
                running[recv] = (proc, job[3])
            for conn in mp.connection.wait(list(running)):
                proc, k = running.pop(conn)
                try:
                    ok, value = conn.recv()
                except EOFError:
                    proc.join()
                    raise CheckFailed(
                        f"the worker process of chunk {k} ended (exit code {proc.exitcode}) "
                        "without its result (killed, or out of memory?); the finished "
                        "chunks are kept: run the sweep again with --resume") from None
                finally:
                    conn.close()
                proc.join()
                if not ok:
                    raise value
                arrived(k, value)
    finally:
        for proc, _ in running.values():
            proc.terminate()
        for proc, _ in running.values():
            proc.join()


def _chunk_to_pipe(job, send, parent: int) -> None:
    """A worker process: one chunk, its result (or its error) sent back. It leaves Ctrl-C
    to the sweep, which ends it, ends quietly on SIGTERM, and ends with the sweep."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    _end_with_parent(parent)
    try:
        result = (True, _chunk_job(job)[1])
    except Exception as exc:
        try:  # the error as it is where it survives the pipe, else its text
            pickle.loads(pickle.dumps(exc))
            result = (False, exc)
        except Exception:
            result = (False, RuntimeError(f"chunk {job[3]}: {type(exc).__name__}: {exc}"))
    send.send(result)
    send.close()


def _end_with_parent(parent: int) -> None:
    """SIGTERM this process when the sweep's process ends, even by SIGKILL (Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before the request took hold
        os._exit(1)


def _run_dask(sweep, scenario, chunks, todo, arrived, scheduler, workers) -> str:
    from distributed import Client, LocalCluster, as_completed  # only for a cluster run

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        where = f"Dask LocalCluster ({workers} workers)"
    else:
        client = Client(scheduler, timeout=10)
        where = f"Dask cluster {scheduler}"
    try:
        futures = {client.submit(run_chunk, sweep, scenario, chunks[k], nthread=1,
                                 key=f"sweep-{sweep.digest[:12]}-chunk-{k}", retries=3): k
                   for k in todo}
        for fut in as_completed(futures):
            arrived(futures[fut], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return where


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------
def assemble(sweep: Sweep, out: Path) -> dict:
    """results.csv from the chunk files in run order, and the statistics per metric."""
    parts = [_read_chunk(out, k) for k in range(len(chunk_ranges(sweep)))]
    runs = np.concatenate([p["runs"] for p in parts])
    samples = np.vstack([p["samples"] for p in parts])
    met = np.vstack([p["metrics"] for p in parts])
    div = np.concatenate([p["diverged"] for p in parts])
    scols = [f"{c} [{v.si_unit}]" for v in sweep.variations for c in v.columns]
    mcols = metric_columns(sweep)
    header = ["run", *scols, "diverged", *mcols]
    lines = [",".join(header)]
    for i in range(runs.size):
        vals = [str(int(runs[i])), *(f"{x:.17g}" for x in samples[i]), str(int(div[i])),
                *("" if math.isnan(x) else f"{x:.17g}" for x in met[i])]
        lines.append(",".join(vals))
    tmp = out / "results.csv.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out / "results.csv")
    stats = {}
    for j, name in enumerate(mcols):
        x = met[:, j][np.isfinite(met[:, j])]
        stats[name] = None if x.size == 0 else {
            "mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
            "p5": float(np.percentile(x, 5)), "p50": float(np.percentile(x, 50)),
            "p95": float(np.percentile(x, 95)), "n": int(x.size)}
    summary = {"sweep": sweep.name, "source": sweep.source, "runs": int(runs.size),
               "diverged": int(div.sum()), "metrics": stats,
               "sampled": {c: {"mean": float(np.mean(samples[:, j])),
                               "std": float(np.std(samples[:, j]))}
                           for j, c in enumerate(scols)}}
    loop = sweep.closed_loop
    if loop is not None:
        summary["closed_loop"] = {
            "controller": loop.controller_source, "axis": loop.axis,
            "reference": loop.signal, "amplitude": float(np.degrees(loop.amplitude)),
            "amplitude_unit": "deg/s" if loop.signal == "phidot" else "deg",
            "start_s": loop.start, "controller_period_s": loop.period,
            "controller_delay_s": loop.design_delay}
        if loop.targets:
            summary["targets"] = targets_summary(loop, mcols, met, div)
    if sweep.keep == "trajectories":
        traj = np.concatenate([p["trajectories"] for p in parts])
        np.save(out / "trajectories.npy", traj)
        summary["trajectories"] = {"file": "trajectories.npy", "shape": list(traj.shape)}
    return summary
