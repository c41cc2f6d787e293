"""CasADi Functions compiled to C, with a persistent on-disk cache of the libraries.

:func:`compile_functions` hashes each Function's CasADi serialisation (its whole
expression graph, which determines the generated C) with the compiler, its flags and
the CasADi version, and loads ``<name>_<hash>.so`` from the
cache folder (``$MOUNTOPT_CACHE``, else ``~/.cache/mountopt``) with ``ca.external``,
compiling it first if it is not there (``$CC``, else gcc, cc or clang; ``-O1``; the
misses are compiled in parallel; a library another process is compiling is waited for,
not compiled twice). The same code always maps to the same library, so a cached
library is never stale; a cold first run pays the code generation and the compiler
(0.2-1 s per Function of the collocation solver), later runs only the serialisation
and the load (milliseconds).

Compiled code evaluates the same operations as CasADi's virtual machine; results agree
to rounding (the C compiler may contract or reorder floating-point operations at -O1
only where IEEE semantics allow, so in practice bit for bit or within a few ulps).

:class:`Bound` evaluates a Function (compiled or not) in place on numpy arrays through
CasADi's buffer interface: no conversion of inputs or outputs (converting a
1800-entry vector to a ``DM`` and back costs ~0.3 ms, more than the compiled
collocation residual itself), about 10 us per call.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: concurrent first runs may compile twice (harmless)
    fcntl = None

from mountopt.infra.cache import cache_dir

FLAGS = ("-O1", "-fPIC", "-shared")


class CompileError(RuntimeError):
    """No compiler, or the compiler failed (the caller falls back to interpreted code)."""


def find_compiler() -> str | None:
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def _library(fn: ca.Function, cc: str, folder: Path) -> tuple[ca.Function, Path, str]:
    # Keyed by the Function's serialisation (its whole expression graph), which
    # determines the generated C: a few ms, where generating the C to hash it took
    # 15-20 ms per Function. The C is generated only to compile a miss.
    key = hashlib.sha256("\0".join([fn.serialize(), os.path.basename(cc), *FLAGS,
                                    ca.__version__]).encode()).hexdigest()[:20]
    return fn, folder / f"{fn.name()}_{key}.so", key


def _code(fn: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    cg.add(fn)
    return cg.dump()


def _compile(code: str, lib: Path, cc: str) -> None:
    lib.parent.mkdir(parents=True, exist_ok=True)
    # One compiler per library at a time across processes (sweep workers start
    # together): the others wait for it and load its result.
    with open(lib.with_suffix(".lock"), "w") as lock:
        if fcntl is not None:
            fcntl.flock(lock, fcntl.LOCK_EX)
        if not lib.exists():
            _compile_locked(code, lib, cc)


def _compile_locked(code: str, lib: Path, cc: str) -> None:
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        src = Path(tmp) / (lib.stem + ".c")
        src.write_text(code)
        out = Path(tmp) / lib.name
        proc = subprocess.run([cc, *FLAGS, str(src), "-o", str(out), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0 or not out.exists():
            raise CompileError(f"{os.path.basename(cc)} failed on {lib.stem}: "
                               + (proc.stderr.strip().splitlines() or ["?"])[-1])
        os.replace(out, lib)  # atomic: concurrent runs never load a partial library


def maybe_compiled(functions: list[ca.Function], jit: bool
                   ) -> tuple[list[ca.Function], str | None]:
    """``functions`` compiled if ``jit`` (else as given) and a notice why not, if the
    compile failed (the interpreted Functions are then returned)."""
    if not jit:
        return functions, None
    try:
        return compile_functions(functions)[0], None
    except CompileError as err:
        return functions, str(err)


def compile_functions(functions: list[ca.Function]) -> tuple[list[ca.Function], int]:
    """The Functions as compiled externals (same names and signatures) and how many of
    them had to be compiled now (0: all from the cache). Raises :class:`CompileError`.
    """
    cc = find_compiler()
    if cc is None:
        raise CompileError("no C compiler (gcc, cc or clang) on PATH")
    folder = cache_dir()
    libs = [_library(f, cc, folder) for f in functions]
    todo = [(fn, lib) for fn, lib, _ in libs if not lib.exists()]
    if todo:
        try:
            with ThreadPoolExecutor(max_workers=max(1, min(len(todo), os.cpu_count() or 1))
                                    ) as pool:
                list(pool.map(lambda t: _compile(_code(t[0]), t[1], cc), todo))
        except OSError as err:
            raise CompileError(f"cannot compile into {folder}: {err}") from None
    out = []
    for f, (_, lib, _) in zip(functions, libs, strict=True):
        try:
            out.append(ca.external(f.name(), str(lib)))
        except RuntimeError as err:
            raise CompileError(f"cannot load {lib}: {err}") from None
    return out, len(todo)


class Bound:
    """A Function evaluated in place: inputs and outputs are numpy arrays bound once.

    ``Bound(fn)`` allocates one float array per output (``out[i]``, the output's
    nonzeros, column-major); :meth:`bind` attaches an input array (kept referenced:
    write into it in place, e.g. ``b.arg[0][:] = w``); calling evaluates and returns
    ``out``. The arrays are reused by every call: copy what must outlive the next one.
    """

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._buf, self._call = fn.buffer()
        self.arg: list[np.ndarray | None] = [None] * fn.n_in()
        self.out = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, o in enumerate(self.out):
            self._buf.set_res(i, memoryview(o))

    def bind(self, i: int, array: np.ndarray) -> np.ndarray:
        """Attach ``array`` (float64, C-contiguous, ``nnz_in(i)`` entries) as input i."""
        if not (isinstance(array, np.ndarray) and array.dtype == np.float64
                and array.flags.c_contiguous and array.size == self.fn.nnz_in(i)):
            raise ValueError(f"bug: input {i} of {self.fn.name()}: needs a C-contiguous "
                             f"float64 array of {self.fn.nnz_in(i)} entries")
        self.arg[i] = array
        self._buf.set_arg(i, memoryview(array.reshape(-1)))
        return array

    def __call__(self) -> list[np.ndarray]:
        if any(a is None for a in self.arg):
            raise RuntimeError(f"bug: {self.fn.name()} called with unbound inputs")
        self._call()
        if self._buf.ret():
            raise RuntimeError(f"{self.fn.name()}: evaluation failed")
        return self.out
