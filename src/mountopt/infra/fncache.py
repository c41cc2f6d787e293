"""Symbolic work cached on disk, keyed by the content it is derived from.

Building an NLP spends most of its set-up time deriving CasADi Functions from others:
the per-point Jacobian and Hessian blocks of the collocation equations, the SX
Jacobian and Hessian of the NLP's other rows (0.1-0.4 s each on the 2-core test
machine). The result is a pure function of the Functions it is derived from, so
:func:`cached` stores it under a key made of

* the CasADi serialisation of the *source* Functions (their whole expression graph,
  every constant included: another engine, bound or mesh gives another key),
* the name of the derivation, a hash of mountopt's own source code (another version
  of the code that derives never reuses this one's results) and the CasADi version,

and a later build of the same problem loads it instead (CasADi's deserialiser;
a loaded Function is the same expression graph, so its values are bit for bit those of
a freshly built one: ``tests/test_fncache.py``).

Files: ``$MOUNTOPT_CACHE/functions/<name>_<key>.casadi.z`` (zlib-compressed
serialisation, up to about 10 MB: results above :data:`MAX_INSTRUCTIONS` are not
stored), written atomically; the folder is kept
under :data:`MAX_BYTES` by deleting the least recently used files, and may be
deleted at any time. ``MOUNTOPT_FUNCTION_CACHE=off`` turns the cache off (every build
derives afresh). A file that cannot be read is derived again and rewritten (with a
warning); a folder that cannot be written leaves the build uncached (with a warning).
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import warnings
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

from mountopt.errors import MountoptInputError
from mountopt.infra.cache import cache_dir

#: Least-recently-used files beyond this total size are deleted after a write.
MAX_BYTES = 256 * 2**20
#: Results with more SX instructions than this are not stored: serialising them
#: costs about as much as a later load saves (the combined mount-system design's
#: NLP derivatives, ~5 M instructions: 400 MB of serialisation), and they would crowd
#: the folder. The default optimisation's largest result has 0.14 M (1.2 MB on disk).
MAX_INSTRUCTIONS = 1_000_000
FORMAT = "mountopt-fncache-1"

Item = ca.Function | ca.Sparsity | str


def enabled() -> bool:
    """Whether the cache is on: ``MOUNTOPT_FUNCTION_CACHE`` unset or on/1/yes/true;
    off/0/no/false turn it off; anything else is refused (a one-line error)."""
    value = os.environ.get("MOUNTOPT_FUNCTION_CACHE", "on").strip().lower()
    if value in ("on", "1", "yes", "true", ""):
        return True
    if value in ("off", "0", "no", "false"):
        return False
    raise MountoptInputError(f"MOUNTOPT_FUNCTION_CACHE={value}: must be on or off")


def folder() -> Path:
    return cache_dir() / "functions"


@functools.cache
def code_hash() -> str:
    """Hash of every source file of the mountopt package (a few ms, once)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def key_of(name: str, sources: Sequence[ca.Function | str]) -> str:
    """The cache key: a hash of the derivation's name, mountopt's code, the CasADi
    version and the serialisation of every source (strings enter as they are)."""
    h = hashlib.sha256()
    for part in (FORMAT, ca.__version__, code_hash(), name):
        h.update(part.encode())
        h.update(b"\0")
    for src in sources:
        text = src if isinstance(src, str) else src.serialize()
        h.update(text.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def cached(name: str, sources: Sequence[ca.Function | str], build: Callable[[], list[Item]]
           ) -> list[Item]:
    """``build()`` (a list of Functions, Sparsity patterns and strings), from the disk
    cache when the same ``sources`` were derived before (see the module docstring)."""
    if not enabled():
        return build()
    path = folder() / f"{name}_{key_of(name, sources)}.casadi.z"
    if path.exists():
        try:
            items = _load(path)
        except (OSError, RuntimeError, zlib.error, ValueError) as err:
            warnings.warn(f"mountopt: function cache {path.name} unreadable ({err}); "
                          "rebuilding it", RuntimeWarning, stacklevel=2)
        else:
            try:
                os.utime(path)  # recently used: kept by the eviction
            except OSError:
                pass
            return items
    items = build()
    if _instructions(items) > MAX_INSTRUCTIONS:
        return items  # storing would cost about what a later load saves
    try:
        _store(path, items)
        _evict(path.parent)
    except OSError as err:
        warnings.warn(f"mountopt: cannot write the function cache in {path.parent} ({err}); "
                      "continuing without it", RuntimeWarning, stacklevel=2)
    return items


def _instructions(items: list[Item]) -> int:
    return sum(f.n_instructions() for f in items
               if isinstance(f, ca.Function) and f.is_a("SXFunction"))


def _load(path: Path) -> list[Item]:
    text = zlib.decompress(path.read_bytes()).decode()
    d = ca.StringDeserializer(text)
    n = d.unpack()
    if not isinstance(n, str) or not n.isdigit():
        raise ValueError("no item count")
    return [d.unpack() for _ in range(int(n))]


def _store(path: Path, items: list[Item]) -> None:
    s = ca.StringSerializer()
    s.pack(str(len(items)))
    for item in items:
        if not isinstance(item, ca.Function | ca.Sparsity | str):
            raise TypeError(f"bug: cannot cache a {type(item).__name__}")
        s.pack(item)
    data = zlib.compress(s.encode().encode(), 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)  # atomic: a concurrent reader never sees a partial file
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _evict(where: Path, max_bytes: int | None = None) -> None:
    limit = MAX_BYTES if max_bytes is None else max_bytes
    files = []
    for p in where.glob("*.casadi.z"):
        try:
            st = p.stat()
        except OSError:
            continue
        files.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in files)
    for _, size, p in sorted(files, key=lambda t: t[0]):
        if total <= limit:
            break
        p.unlink(missing_ok=True)
        total -= size
