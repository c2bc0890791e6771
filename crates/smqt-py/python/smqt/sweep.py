"""Studies from Python: :func:`sweep` runs a study (a grid or Monte Carlo set of closed-loop runs)
on all local cores or as Ray tasks, and returns one pyarrow Table with a row per run.

A study (TOML; the format is ``studies/README.md``) names a base scenario and the scenario keys
that vary; ``smqt._native.Study`` compiles it (every run's scenario is validated before any run
starts) and runs any subset of its runs, returning Arrow IPC bytes. Runs are independent,
single-threaded and deterministic per seed, so any split of the run indices over workers gives
the same rows; :func:`sweep` puts them back in run-index order, and the table is the same, bit
for bit except the wall-time column, whatever the executor and the number of workers.

pyarrow is needed here only (``pip install pyarrow``; the rest of smqt does not use it); Ray only
for ``executor="ray"`` (``pip install smqt[ray]``).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

__all__ = ["sweep", "study_text", "default_batch_size", "WALL_TIME_COLUMNS", "toml_dumps"]

StudyLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]

#: Columns that hold wall-clock measurements (differ between two runs of the same study).
WALL_TIME_COLUMNS = ("wall_time",)

#: Ray's cost of one task, per worker slot, on this project's 2-core machine (a round trip of a
#: task running an empty batch, the worker's compiled study cached; measured by
#: ``benches/sweep.sh``): 1.5-1.7 ms of wall time per task with 2 workers, so about 3 ms of a
#: worker's time. Compiling the study costs a worker about 4 ms, once per study.
TASK_OVERHEAD_S = 3e-3
#: Fewest runs per task: a run of a scenario worth sweeping costs 20-40 ms (5-8 s of simulated
#: S2QT/S3QT on rapier), so 4 runs keep the task overhead under 4 %.
MIN_BATCH = 4
#: Batches per worker, so that a slow batch at the end does not leave cores idle.
BATCHES_PER_WORKER = 4
#: Most runs in one batch (bounds a task's result size and keeps the progress fine-grained).
MAX_BATCH = 256


def _pyarrow():
    try:
        import pyarrow  # noqa: F401
        import pyarrow.ipc  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "smqt.sweep needs pyarrow (the results are an Arrow table): pip install pyarrow "
            "(or pip install smqt[ray] for the Ray executor, which brings it)"
        ) from e
    return pyarrow


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(
            'smqt.sweep(executor="ray") needs Ray: pip install smqt[ray] (Ray is an optional '
            'extra of smqt; executor="local" runs on all cores of this machine without it)'
        ) from e
    return ray


# ---------------------------------------------------------------------------------------------
# study argument -> (text, source)


def _toml_key(k: str) -> str:
    if k and all(c.isalnum() or c in "-_" for c in k):
        return k
    return _toml_str(k)


def _toml_str(s: str) -> str:
    out = ['"']
    for c in s:
        if c == '"':
            out.append('\\"')
        elif c == "\\":
            out.append("\\\\")
        elif c == "\n":
            out.append("\\n")
        elif c == "\t":
            out.append("\\t")
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # shortest round-trip form: the study sees the same f64
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (os.PathLike,)):
        return _toml_str(os.fspath(v))
    if isinstance(v, Mapping):
        items = ", ".join(f"{_toml_key(str(k))} = {_toml_value(x, f'{where}.{k}')}" for k, x in v.items())
        return "{ " + items + " }" if items else "{}"
    if hasattr(v, "tolist"):  # numpy scalars and arrays
        return _toml_value(v.tolist(), where)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, f"{where}[{i}]") for i, x in enumerate(v)) + "]"
    raise TypeError(f"study dict: {where}: cannot write a {type(v).__name__} as TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _toml_table(d: Mapping[str, Any], path: List[str], out: List[str]) -> None:
    scalars = [(k, v) for k, v in d.items() if not isinstance(v, Mapping) and not _is_table_array(v)]
    tables = [(k, v) for k, v in d.items() if isinstance(v, Mapping)]
    arrays = [(k, v) for k, v in d.items() if _is_table_array(v)]
    where = ".".join(path) or "<top>"
    for k, v in scalars:
        out.append(f"{_toml_key(str(k))} = {_toml_value(v, f'{where}.{k}')}")
    for k, v in tables:
        sub = path + [_toml_key(str(k))]
        out.append("")
        out.append(f"[{'.'.join(sub)}]")
        _toml_table(v, sub, out)
    for k, v in arrays:
        sub = path + [_toml_key(str(k))]
        for item in v:
            out.append("")
            out.append(f"[[{'.'.join(sub)}]]")
            _toml_table(item, sub, out)


def toml_dumps(d: Mapping[str, Any]) -> str:
    """A dict (the keys of a study or scenario file) as TOML text; floats round-trip exactly."""
    out: List[str] = []
    _toml_table(d, [], out)
    return "\n".join(out).lstrip("\n") + "\n"


def study_text(study: StudyLike) -> Tuple[str, Optional[Path]]:
    """The study's TOML text and the file it came from (None for text or a dict).

    ``study`` is a path to a study file, TOML text, or a dict with the study file's keys
    (``{"study": {...}, "axis": [{...}, ...]}``). A string is a path when it names an existing
    file or ends in ``.toml`` and holds no newline; anything else is TOML text.
    """
    if isinstance(study, Mapping):
        return toml_dumps(study), None
    if isinstance(study, os.PathLike):
        p = Path(os.fspath(study))
        return p.read_text(encoding="utf-8"), p
    if isinstance(study, str):
        if "\n" not in study and (study.endswith(".toml") or os.path.isfile(study)):
            p = Path(study)
            return p.read_text(encoding="utf-8"), p
        return study, None
    raise TypeError(f"study: expected a path, TOML text or a dict, got {type(study).__name__}")


def _source(study: StudyLike) -> Tuple[str, str]:
    """(text, origin) of the study: ``origin`` is the study file's path as given (errors name
    it; a relative ``base`` or ``log_dir`` is found beside it), or ``<study>`` in the current
    folder for text and dicts."""
    text, path = study_text(study)
    return text, (str(path) if path is not None else "<study>")


def _portable(source: Tuple[str, str]) -> Tuple[str, str]:
    """The source with an absolute origin, so that a relative ``base`` or ``log_dir`` resolves to
    the same file on every Ray worker, whatever its working directory."""
    text, origin = source
    return text, os.path.abspath(origin)


def _compile(text: str, origin: str):
    """``smqt._native.Study(text, origin)``; an invalid study is a :class:`smqt.ConfigError`
    (file:line:column: key.path: message) raised before any run."""
    from . import _native

    try:
        return _native.Study(text, origin)
    except _native.ConfigError:
        raise
    except _native.InputError as e:  # the native class reports a bad study as an input error
        raise _native.ConfigError(str(e)) from None


# ---------------------------------------------------------------------------------------------
# batches


def default_batch_size(n_runs: int, workers: int) -> int:
    """Runs per Ray task: ``BATCHES_PER_WORKER`` batches per worker, so that every worker stays
    busy to the end, but at least ``MIN_BATCH`` runs (task overhead < 4 % of the batch) unless
    that would leave a worker without a batch, and at most ``MAX_BATCH``.

    200 runs on 2 workers: 25 per task (8 tasks); 20 runs: 4 (5 tasks); 10⁶ runs: 256.
    """
    if n_runs <= 0:
        return 1
    w = max(1, workers)
    balanced = math.ceil(n_runs / (w * BATCHES_PER_WORKER))
    floor = min(MIN_BATCH, math.ceil(n_runs / w))
    return max(1, min(MAX_BATCH, max(balanced, floor)))


def _batches(n_runs: int, size: int) -> List[List[int]]:
    return [list(range(i, min(i + size, n_runs))) for i in range(0, n_runs, size)]


class _Progress:
    """One stderr line: runs done, runs/s, ETA (redrawn in place on a terminal)."""

    def __init__(self, total: int, enabled: bool, label: str) -> None:
        self.total = total
        self.enabled = enabled and total > 0
        self.label = label
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.tty = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()

    def update(self, done: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        el = max(now - self.t0, 1e-9)
        rate = done / el
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        line = f"{self.label}: {done}/{self.total} runs, {rate:.1f} runs/s, ETA {eta:.0f} s"
        if final:
            line = f"{self.label}: {done}/{self.total} runs in {el:.1f} s ({rate:.1f} runs/s)"
        if self.tty:
            sys.stderr.write("\r" + line.ljust(72) + ("\n" if final else ""))
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


# ---------------------------------------------------------------------------------------------
# executors


def _table(pa, ipc: bytes):
    return pa.ipc.open_stream(pa.py_buffer(ipc)).read_all()


def _empty(pa, st):
    return pa.ipc.open_stream(pa.py_buffer(st.schema_ipc())).schema.empty_table()


def _run_local(pa, st, workers: Optional[int], progress: bool):
    n = st.n_runs
    if n == 0:
        return _empty(pa, st)
    bar = _Progress(n, progress, "sweep (local)")
    if bar.enabled:  # the native pool reports nothing until it is done: say what it does
        w = workers if workers is not None else (os.cpu_count() or 1)
        sys.stderr.write(f"sweep (local): {n} runs on {w} worker(s)\n")
    ipc = st.run_all(workers) if workers is not None else st.run_all()
    bar.update(n, final=True)
    return _table(pa, ipc)


# Ray worker side: one compiled Study per worker process and study (a task of a study the process
# has seen reuses it; the text and origin are the key, so two studies never mix).
_WORKER_STUDIES: Dict[str, Any] = {}


def _worker_run_batch(source: Tuple[str, str], indices: Sequence[int]) -> bytes:
    """A Ray task: the runs ``indices`` of the study ``source`` = (text, origin), as IPC bytes."""
    key = source[0] + "\0" + source[1]
    st = _WORKER_STUDIES.get(key)
    if st is None:
        if len(_WORKER_STUDIES) > 8:
            _WORKER_STUDIES.clear()
        st = _compile(*source)
        _WORKER_STUDIES[key] = st
    return st.run_batch(list(indices))


def _run_ray(pa, st, source: Tuple[str, str], workers: Optional[int], batch_size: Optional[int], progress: bool):
    ray = _ray()
    n = st.n_runs
    if n == 0:
        return _empty(pa, st)
    if not ray.is_initialized():
        # RAY_ADDRESS set: join that cluster; otherwise start a local one on this machine's cores.
        ray.init(address=os.environ.get("RAY_ADDRESS") or None)
    cpus = int(ray.cluster_resources().get("CPU", 1)) or 1
    parallel = max(1, min(cpus, workers)) if workers is not None else cpus
    size = batch_size if batch_size is not None else default_batch_size(n, parallel)
    if size < 1:
        raise ValueError(f"batch_size: must be ≥ 1, got {size}")
    batches = _batches(n, size)
    remote = ray.remote(num_cpus=1, max_retries=0)(_worker_run_batch)
    source_ref = ray.put(source)
    bar = _Progress(n, progress, "sweep (ray)")
    results: Dict[int, bytes] = {}
    pending: Dict[Any, int] = {}
    next_batch = 0
    done = 0
    try:
        while next_batch < len(batches) or pending:
            # keep at most `parallel` × 2 tasks in flight: `workers` caps the cores used
            while next_batch < len(batches) and len(pending) < 2 * parallel:
                pending[remote.remote(source_ref, batches[next_batch])] = next_batch
                next_batch += 1
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                b = pending.pop(ref)
                results[b] = ray.get(ref)
                done += len(batches[b])
            bar.update(done)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    bar.update(done, final=True)
    tables = [_table(pa, results[b]) for b in range(len(batches))]
    return pa.concat_tables(tables)


def sweep(
    study: StudyLike,
    executor: str = "local",
    workers: Optional[int] = None,
    batch_size: Optional[int] = None,
    progress: bool = True,
):
    """Run every run of a study and return one ``pyarrow.Table``, a row per run in run order.

    Parameters
    ----------
    study
        A study file path, TOML text, or a dict with the study file's keys
        (``studies/README.md``). It is compiled first: a bad study raises
        :class:`smqt.ConfigError` (with file:line:column for a file) before any run starts.
    executor
        ``"local"``: every core of this machine (``smqt._native.Study.run_all``, the GIL released).
        ``"ray"``: batches of runs as Ray tasks. If Ray is not initialised, ``ray.init()`` is
        called, which joins the cluster named by ``RAY_ADDRESS`` or else starts a local one; a
        ``ray.init(address=...)`` done before is used as it is. Each task compiles the study
        from its text (a base scenario *file*, found relative to the study file, must be readable
        on the workers at the same absolute path: a local cluster or a shared file system) and
        returns its rows as Arrow IPC bytes.
    workers
        Local: threads (default: all cores). Ray: at most this many tasks at once (default: the
        cluster's CPUs).
    batch_size
        Ray: runs per task (default :func:`default_batch_size`).
    progress
        Print runs done, runs/s and the ETA to stderr.

    Returns
    -------
    pyarrow.Table
        One row per run: the axis values, the seed, the kept metrics, the outcome, the wall time,
        the log path if kept (the schema of ``smqt sweep -o results.parquet``). ``.to_pandas()``
        gives a DataFrame when pandas is installed. A run that fails (diverges) is a row whose
        outcome says so; it never ends the study.
    """
    pa = _pyarrow()
    if executor not in ("local", "ray"):
        raise ValueError(f'executor: expected "local" or "ray", got {executor!r}')
    if workers is not None and workers < 1:
        raise ValueError(f"workers: must be ≥ 1, got {workers}")
    if executor == "ray":
        _ray()  # the clear "pip install smqt[ray]" error before anything else
    source = _source(study)
    st = _compile(*source)
    if executor == "local":
        return _run_local(pa, st, workers, progress)
    return _run_ray(pa, st, _portable(source), workers, batch_size, progress)
