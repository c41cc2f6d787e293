"""A caching C compiler for CasADi's JIT: ``python jitcache.py VERSION CC ARGS...``.

CasADi's ``shell`` JIT compiles every generated source with ``CC FLAGS -c SRC -o OBJ``
and links the object itself. Given as the JIT's ``compiler`` (see
:func:`jit_compiler`), this module keys each compilation on the source text, the
compiler, its flags and the CasADi version, and keeps the object file in
``<cache>/jit/`` (the cache folder of :mod:`mountopt.compiled`: ``$MOUNTOPT_CACHE`` or
``~/.cache/mountopt``). The same source always gives the same object, so a cached one
is never stale; a repeated JIT build (every sweep worker, every ``--jit`` run after the
first) then costs the code generation and the link, not the compiler. Anything that is
not a plain ``-c SRC -o OBJ`` call, or any failure of the cache itself, is passed
straight to the compiler. The file runs as a script, importing nothing of mountopt or
CasADi, so each compiler call costs a bare Python start (~30 ms).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path


def cache_dir() -> Path:
    """mountopt's cache folder: ``$MOUNTOPT_CACHE``, else ``~/.cache/mountopt``."""
    env = os.environ.get("MOUNTOPT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "mountopt"


def jit_compiler(cc: str) -> str:
    """The ``jit_options["compiler"]`` string that routes ``cc`` through the cache."""
    import casadi

    return " ".join(shlex.quote(part) for part in (
        sys.executable, str(Path(__file__).resolve()), casadi.__version__, cc))


def _key(version: str, cc: str, args: list[str], src: Path) -> str:
    flags = [a for a in args if a != str(src) and not a.endswith(".o")]
    h = hashlib.sha256()
    for part in (os.path.basename(cc), *flags, version):
        h.update(part.encode() + b"\0")
    h.update(src.read_bytes())
    return h.hexdigest()[:24]


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print("usage: python jitcache.py CASADI_VERSION CC ARGS...", file=sys.stderr)
        return 2
    version, cc, args = argv[0], argv[1], argv[2:]
    try:
        out = Path(args[args.index("-o") + 1])
        (src,) = [Path(a) for a in args if a.endswith(".c")]
        cacheable = "-c" in args and out.suffix == ".o"
    except (ValueError, IndexError):
        cacheable = False
    if not cacheable:
        return subprocess.call([cc, *args])
    try:
        folder = cache_dir() / "jit"
        hit = folder / f"{_key(version, cc, args, src)}.o"
        if hit.exists():
            shutil.copyfile(hit, out)
            return 0
    except OSError:
        return subprocess.call([cc, *args])
    rc = subprocess.call([cc, *args])
    if rc == 0:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / f".{hit.name}.{os.getpid()}"
            shutil.copyfile(out, tmp)
            os.replace(tmp, hit)  # atomic: a concurrent run never reads a partial object
        except OSError:
            pass  # the cache is an optimisation only
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
