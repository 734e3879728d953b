"""A loop's own DP5 rows integrator: the shared one's functions with the loop's ``ev`` inlined.

The shared integrators (:mod:`eatrun.engine.compiled.rows`) take the loop's ``ev`` and ``vw`` as
first-class functions, so one cached machine code serves every loop but ``ev`` is called through
a function pointer. This module writes, per loop structure, a second generated module beside the
loop's own (:mod:`eatrun.engine.compiled.generate`) holding *the same functions* (the DP5 loop,
the sample fold, the path views, the hold of r and the first step, the rows loop), taken from
their source by :func:`specialised_source`: the ``ev`` and ``vw`` parameters dropped, so they
name the loop's module-global dispatchers, and in the DP5 loop ``ev`` inlined by numba
(``inline="always"``; its fastmath flags are the DP5 loop's, :data:`integrate.DP5_FASTMATH`).
Every function keeps its own compile flags, so the results are the shared integrator's to the bit
(tests/engine/test_perloop.py holds them equal on every kind of loop).

numba caches it on disk (``cache=True`` on the entry point ``rows_dp5``: with ``ev`` a global
there is no dispatcher argument, whose address would make the machine code uncacheable). It
costs a compile of its own (about 10-20 s per loop structure), so :mod:`eatrun.engine.compiled.batch`
uses it only once it is in the cache, and compiles it in a background process
(:func:`prefetch`) for loops that have already cost more than :data:`AFTER_S` of kernel time.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import inspect
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from eatrun import __version__
from eatrun.engine.compiled import integrate, rows, slide, views
from eatrun.engine.compiled.generate import PACKAGE, KernelKey, cache_root, import_source, load, memoized

SPECIALISED: tuple[tuple[ModuleType, str], ...] = (
    (slide, "_sigma_around"), (slide, "_trapped"), (slide, "_released"), (slide, "_first_step"),
    (slide, "_restart"), (views, "_fold_views"), (integrate, "_sample"), (integrate, "_integrate_dp5"),
    (rows, "_one_dp5"), (rows, "_rows_dp5"))
"""The functions that take ``ev`` or ``vw`` (or call one that does) on the DP5 rows path, in
definition order (callees first)."""
INLINE = {"_integrate_dp5": "ev"}
"""Where the loop's ``ev`` / ``vw`` is inlined by numba, if its compile flags equal the caller's
(a numba-inlined callee is compiled with its caller's flags; :func:`_same_flags`); elsewhere it
is a direct call to its own machine code. The caller must declare its ``fastmath``: a function
that does not inherits its caller's (numba's ``inherit_if_not_set``), so ``_fold_views`` runs
with the DP5 loop's flags, and ``vw`` inlined there (tried: a further 3-4 % per run) moved
``path_error_final`` of Table 1 by 2e-21 m (vw is compiled strict on its own)."""
_FLAG_KEYS = ("error_model", "_nrt", "fastmath", "boundscheck")
ALIASES = {"_dp5_jit": "_one_dp5"}
"""Dispatcher names in the specialised functions' bodies -> the specialised function."""
ENTRY = "_rows_dp5"
"""Compiled with ``cache=True`` (the others are compiled into it)."""
_DEPENDENCIES = ("perloop", "rows", "integrate", "views", "columns", "generate", "sincos", "jit", "history", "slide")
"""The modules whose text the specialised module is a function of (hashed into its name)."""

AFTER_S = 10.0
"""Core-seconds of shared-integrator time on one loop structure in one process after which its
per-loop integrator is compiled in the background (:func:`note_work`): a loop that cost that much
once is a loop a user sweeps (about 4,000 Table 1 runs); smaller sweeps, tests and the first use
on a fresh machine never start it."""
ENV = "EATRUN_PERLOOP"
"""``0``: never use nor compile per-loop integrators (the shared one runs every loop)."""


def enabled() -> bool:
    return os.environ.get(ENV, "1") != "0"


def _dispatcher(mod: ModuleType, name: str) -> Any:
    """The numba dispatcher whose compile flags the specialised copy of ``mod.name`` keeps."""
    if mod is rows:
        return {"_one_dp5": rows._dp5_jit}.get(name)
    return getattr(mod, name)


def _flags(mod: ModuleType, name: str) -> dict[str, Any]:
    d = _dispatcher(mod, name)
    opts = dict(d.targetoptions) if d is not None else {"error_model": "numpy"}
    opts.pop("cache", None)
    opts.pop("nopython", None)  # njit's own
    if name == ENTRY:
        opts.update(cache=True, nogil=True, error_model="numpy")
    return opts


def _where(name: str) -> tuple[ModuleType, str]:
    return next((m, n) for m, n in SPECIALISED if n == name)


def _loop_flags(d: Any) -> dict[str, Any]:
    """The compile flags of the loop module's dispatcher ``d`` (ev or vw)."""
    return dict(d.targetoptions)


def _flags_text(opts: dict[str, Any]) -> str:
    """njit keywords as deterministic text (a set of fastmath flags sorted: the module's name hashes it)."""
    parts = []
    for k in sorted(opts):
        v = opts[k]
        parts.append(f"{k}={{{', '.join(repr(x) for x in sorted(v))}}}" if isinstance(v, (set, frozenset))
                     else f"{k}={v!r}")
    return ", ".join(parts)


class _Specialise(ast.NodeTransformer):
    """Drop the ``ev``/``vw`` parameters and arguments; name the specialised callees; inline ``ev``."""

    def __init__(self, names: set[str], inline: str | None) -> None:
        self.names, self.inline = names, inline
        self.used: set[str] = set()
        self.depth = 0

    def _loop(self, node: ast.AST) -> ast.AST:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1
        return node

    visit_For = visit_While = _loop

    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.AST:
        node.args.args = [a for a in node.args.args if a.arg not in ("ev", "vw")]
        for a in node.args.args:
            a.annotation = None
        node.returns = None
        node.decorator_list = []
        self.generic_visit(node)
        return node

    def visit_Call(self, node: ast.Call) -> ast.AST:
        f = node.func
        if isinstance(f, ast.Name) and f.id in self.names:  # before the names below are renamed
            node.args = [a for a in node.args if not (isinstance(a, ast.Name) and a.id in ("ev", "vw"))]
        self.generic_visit(node)
        return node

    def visit_Name(self, node: ast.Name) -> ast.AST:
        node.id = ALIASES.get(node.id, node.id)
        if node.id == self.inline and self.depth > 0:  # the calls in the step loop, not the one-off first
            node.id = f"_{self.inline}_inline"
        self.used.add(node.id)
        return node


def _sources_digest() -> str:
    return hashlib.sha256(b"".join(inspect.getsource(importlib.import_module(f"eatrun.engine.compiled.{m}")).encode()
                                   for m in _DEPENDENCIES)).hexdigest()[:16]


def _same_flags(a: dict[str, Any], b: dict[str, Any]) -> bool:
    def norm(v: Any) -> Any:
        return sorted(v) if isinstance(v, (set, frozenset, list, tuple)) else v

    return all(norm(a.get(k)) == norm(b.get(k)) for k in _FLAG_KEYS)


def specialised_source(loop_module: str) -> str:
    """The text of the per-loop DP5 rows module of the generated module ``loop_module``
    (``eatrun_kernels.k_...``): :data:`SPECIALISED` from their source, with ``ev``/``vw`` its."""
    names = {n for _, n in SPECIALISED} | set(ALIASES)
    loop = importlib.import_module(loop_module)
    inlined = {fn: arg for fn, arg in INLINE.items()
               if "fastmath" in _flags(*_where(fn)) and _same_flags(_loop_flags(getattr(loop, arg)), _flags(*_where(fn)))}
    defined = {n for _, n in SPECIALISED} | {"ev", "vw"} | {f"_{a}_inline" for a in inlined.values()}
    imports: dict[str, tuple[str, Any]] = {}
    bodies = []
    for mod, name in SPECIALISED:
        obj = getattr(mod, name)
        fn = ast.parse(textwrap.dedent(inspect.getsource(getattr(obj, "py_func", obj)))).body[0]
        tr = _Specialise(names, inlined.get(name))
        tr.visit(fn)
        for n in sorted(tr.used - defined):
            if n in vars(mod):
                val = vars(mod)[n]
                prev = imports.get(n)
                if prev is not None and prev[1] is not val:
                    raise RuntimeError(f"perloop: {n} means different objects in {prev[0]} and {mod.__name__}")
                imports[n] = (mod.__name__, val)
        bodies.append(f"@njit({_flags_text(_flags(mod, name))})\n{ast.unparse(fn)}\n")
    L = [f'"""Generated by eatrun {__version__} (eatrun.engine.compiled.perloop); do not edit.',
         "", f"The DP5 rows integrator of {loop_module}, with {', '.join(sorted(set(inlined.values()))) or 'nothing'} "
         "inlined.", '"""',
         f"# sources of eatrun.engine.compiled ({', '.join(_DEPENDENCIES)}): {_sources_digest()}",
         "from eatrun.engine.compiled.jit import njit",
         f"from {loop_module} import ev, vw"]
    by_mod: dict[str, list[str]] = {}
    for n, (m, _) in sorted(imports.items()):
        if n != "njit":
            by_mod.setdefault(m, []).append(n)
    for m, ns in sorted(by_mod.items()):
        L.append(f"from {m} import {', '.join(ns)}")
    L.append("")
    for arg in sorted(set(inlined.values())):
        opts = {k: v for k, v in _loop_flags(getattr(loop, arg)).items() if k in _FLAG_KEYS and v is not None}
        L.append(f"_{arg}_inline = njit({_flags_text({**opts, 'inline': 'always'})})({arg}.py_func)")
    L += ["\n" + b for b in bodies]
    L += [f"rows_dp5 = {ENTRY}", ""]
    return "\n".join(L)


_LOADED: dict[KernelKey, ModuleType] = {}
_LOCK = threading.Lock()


def module(key: KernelKey) -> ModuleType:
    """The per-loop module of ``key`` (written and imported if need be; nothing is compiled)."""
    return memoized(_LOADED, _LOCK, key, lambda: import_source("p", specialised_source(load(key).__name__)))


def _signature() -> Any:
    return rows._rows_signature().args[2:]


_READY: dict[KernelKey, Any] = {}


def cached(key: KernelKey) -> Any:
    """The loop's compiled ``rows_dp5(Y0, I, F, t0, dt, n_steps, sample_every, tol, M, Yout)`` if
    numba's cache holds it (loaded here, never compiled), else None."""
    fn = _READY.get(key)
    if fn is not None:
        return fn
    d = module(key).rows_dp5
    sig = _signature()
    try:  # the cache branch of numba's Dispatcher.compile, without its compile fallback
        from numba.core.compiler_lock import global_compiler_lock

        with global_compiler_lock:
            if tuple(sig) not in d.overloads:
                cres = d._cache.load_overload(sig, d.targetctx)
                if cres is None:
                    return None
                d.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
                d.add_overload(cres)
    except Exception:  # noqa: BLE001 - numba's internals changed: use the shared integrator
        return None
    _READY[key] = d
    return d


def compile_now(key: KernelKey) -> Any:
    """Compile (or load) the loop's per-loop integrator in this process."""
    d = module(key).rows_dp5
    d.compile(_signature())
    _READY[key] = d
    return d


_PROBED: set[KernelKey] = set()
_REPROBED: set[KernelKey] = set()


def available(key: KernelKey) -> Any:
    """:func:`cached`, probing numba's cache once per process and loop structure, and once more
    after a background compile started here has ended; None where the module cannot be written
    (:func:`specialised_source` reads the package's source)."""
    if not enabled():
        return None
    fn = _READY.get(key)
    if fn is not None:
        return fn
    if key in _PROBED:
        if key in _REPROBED or not finished(key):
            return None
        _REPROBED.add(key)
    _PROBED.add(key)
    try:
        return cached(key)
    except (OSError, RuntimeError, SyntaxError):
        return None


_WORK: dict[KernelKey, float] = {}
_JOBS: dict[KernelKey, subprocess.Popen[bytes]] = {}


def _lock_path(key: KernelKey) -> Path:
    return cache_root() / PACKAGE / f"{module(key).__name__.split('.')[-1]}.compiling"


def note_work(key: KernelKey, core_seconds: float) -> None:
    """Count shared-integrator time spent on ``key``; past :data:`AFTER_S` start :func:`prefetch`."""
    w = _WORK.get(key, 0.0) + core_seconds
    _WORK[key] = w
    if w >= AFTER_S and key not in _JOBS:
        prefetch(key)


def prefetch(key: KernelKey) -> None:
    """Compile the per-loop integrator of ``key`` into numba's cache in a background process at the
    lowest priority (it takes a core only when one is idle), unless the shared integrator is
    itself still compiling (:func:`eatrun.engine.compiled.rows.prefetch`), or another process
    is already at it (a lock file younger than 10 minutes). The process is left to finish on its
    own (it exits after the compile)."""
    if key in _JOBS or rows._PREFETCH or not enabled():
        return
    lock = _lock_path(key)
    try:
        if time.time() - lock.stat().st_mtime < 600.0:
            return
        lock.unlink()
    except OSError:
        pass
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.close(fd)
    except OSError:
        return
    mod = module(key)
    code = ("import os, sys\nos.nice(19)\nimport importlib\n"
            f"from pathlib import Path\nsys.path.insert(0, {str(cache_root())!r})\n"
            "try:\n"
            "    from eatrun.engine.compiled.perloop import _signature\n"
            f"    importlib.import_module({mod.__name__!r}).rows_dp5.compile(_signature())\n"
            "finally:\n"
            f"    Path({str(lock)!r}).unlink(missing_ok=True)\n")
    try:
        _JOBS[key] = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        lock.unlink(missing_ok=True)


def finished(key: KernelKey) -> bool:
    """A background compile of ``key`` started here has ended (then :func:`cached` may find it)."""
    job = _JOBS.get(key)
    return job is not None and job.poll() is not None


__all__ = ["AFTER_S", "ENV", "SPECIALISED", "available", "cached", "compile_now", "enabled", "finished", "module", "note_work",
           "prefetch", "specialised_source"]
