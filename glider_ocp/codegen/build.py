"""Building the generated code: the compiler, its flags, the OCP solver's library, ctypes.

``--verify`` compiles the sources with the system C compiler (``$CC``, else ``cc``, ``gcc``,
``clang``; :func:`find_compiler`) with :data:`~.emit.CFLAGS` (``-std=c99 -O2 -Wall -Wextra
-Werror``; ``--cflags`` adds flags), links ``libglider.so`` and the example program
(:func:`build`) and loads the library with ctypes (:class:`CFunction`). The IPOPT cycle OCP
adds IPOPT's headers and library, by default the copy in the casadi wheel
(:func:`solver_flags`, :func:`casadi_dir`, :func:`ipopt_available`).
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import InfeasibleError, InputError
from .emit import CFLAGS, EXAMPLE, LIBNAME
from .entrypoints import DEFAULT_OCP_SOLVER, EntryPoint

__all__ = ["CFunction", "build", "casadi_dir", "find_compiler", "ipopt_available",
           "sanitizer_supported", "solver_flags"]


def casadi_dir() -> Path:
    """The casadi package folder: IPOPT, fatrop and blasfeo libraries and their headers."""
    return Path(ca.__file__).resolve().parent


def solver_flags(targets, ocp_solver: str) -> dict[str, object]:
    """Compiler and linker flags of the OCP solver's library (none but libm without it).

    ``{"cflags": [...], "libs": [...], "include_dir": str | None, "library_dir": str | None,
    "libraries": [names]}``. IPOPT defaults to the copy in the casadi wheel; the environment
    variables ``IPOPT_CFLAGS`` and ``IPOPT_LIBS`` replace the flags (as they do in the
    generated Makefile).
    """
    none = {"cflags": [], "libs": [], "include_dir": None, "library_dir": None,
            "libraries": []}
    if "ocp" not in targets or ocp_solver == "sqpmethod":
        return none
    d = casadi_dir()
    names = ["ipopt"] if ocp_solver == "ipopt" else ["fatrop", "blasfeo"]
    cflags = [f"-I{d / 'include'}"]
    libs = [f"-L{d}", f"-Wl,-rpath,{d}", *(f"-l{n}" for n in names)]
    if ocp_solver == "ipopt":
        if os.environ.get("IPOPT_CFLAGS") is not None:
            cflags = shlex.split(os.environ["IPOPT_CFLAGS"])
        if os.environ.get("IPOPT_LIBS") is not None:
            libs = shlex.split(os.environ["IPOPT_LIBS"])
    return {"cflags": cflags, "libs": libs, "include_dir": str(d / "include"),
            "library_dir": str(d), "libraries": names}


def ipopt_available() -> bool:
    """Whether IPOPT's C header and library are where :func:`solver_flags` looks."""
    d = casadi_dir()
    return ((d / "include" / "coin-or" / "IpStdCInterface.h").is_file()
            and any(d.glob("libipopt.so*")))


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the path."""
    cands = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for c in cands:
        path = shutil.which(c.split()[0]) if c else None
        if path:
            return c
    raise InputError("no C compiler found: set CC or install gcc/clang (needed by --verify)")


def build(cc: str, out: Path, targets, jobs: int = 2, flags=(), suffix: str = "",
          library: bool = True, solver: str | None = None) -> float:
    """Compile the sources to objects in parallel, link the library and the example.

    ``flags`` are added to :data:`CFLAGS` (and to the link); ``solver`` (the cycle OCP's,
    when ``ocp`` is a target) adds its headers and libraries (:func:`solver_flags`). The
    example is written as ``glider_example{suffix}``. Returns the wall time [s]; raises
    InfeasibleError with the first compiler error line.
    """
    srcs = [f"glider_{t}.c" for t in targets] + [f"{EXAMPLE}.c"]
    sf = solver_flags(targets, solver or DEFAULT_OCP_SOLVER)
    flags = list(flags)
    t0 = time.perf_counter()
    # the largest first: with two jobs the OCP (megabytes) compiles beside all the others
    pending = sorted(srcs, key=lambda s: -(out / s).stat().st_size)
    running: list[tuple[str, subprocess.Popen]] = []
    failed = None
    while pending or running:
        while pending and len(running) < max(1, jobs):
            s = pending.pop(0)
            cmd = [*cc.split(), *CFLAGS, *flags, *sf["cflags"], "-fPIC", "-c", "-o",
                   s[:-2] + suffix + ".o", s]
            running.append((s, subprocess.Popen(cmd, cwd=out, stdout=subprocess.PIPE,
                                                stderr=subprocess.PIPE, text=True)))
        s, proc = running.pop(0)
        _, err = proc.communicate()
        if proc.returncode and failed is None:
            lines = [ln for ln in err.splitlines() if "error" in ln] or err.splitlines()
            failed = lines[0].strip() if lines else f"{s}: compiler exit {proc.returncode}"
    if failed:
        raise InfeasibleError(f"C compilation failed: {failed}")
    objs = [s[:-2] + suffix + ".o" for s in srcs]
    libs = [*sf["libs"], "-lm"]
    links = [[*cc.split(), *flags, "-o", EXAMPLE + suffix, objs[-1], *objs[:-1], *libs]]
    if library:
        links.insert(0, [*cc.split(), *flags, "-shared", "-o", LIBNAME, *objs[:-1], *libs])
    for cmd in links:
        r = subprocess.run(cmd, cwd=out, capture_output=True, text=True)
        if r.returncode:
            raise InfeasibleError(f"C link failed: {(r.stderr or 'linker error').splitlines()[0]}")
    for o in objs:
        (out / o).unlink(missing_ok=True)
    return time.perf_counter() - t0


class CFunction:
    """A generated entry point loaded with ctypes; called like the CasADi Function."""

    def __init__(self, lib: ctypes.CDLL, ep: EntryPoint):
        self.ep, self.lib = ep, lib
        n = ep.name
        LL = ctypes.c_longlong
        self._f = getattr(lib, n)
        self._f.restype = ctypes.c_int
        self._f.argtypes = [ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
                            ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
                            ctypes.POINTER(LL), ctypes.POINTER(ctypes.c_double), ctypes.c_int]
        sz = [LL() for _ in range(4)]
        getattr(lib, n + "_work")(*[ctypes.byref(s) for s in sz])
        self.work = dict(zip(("sz_arg", "sz_res", "sz_iw", "sz_w"),
                             (int(s.value) for s in sz), strict=True))
        self._arg = (ctypes.POINTER(ctypes.c_double) * max(self.work["sz_arg"], 1))()
        self._res = (ctypes.POINTER(ctypes.c_double) * max(self.work["sz_res"], 1))()
        self._iw = (LL * max(self.work["sz_iw"], 1))()
        self._w = (ctypes.c_double * max(self.work["sz_w"], 1))()
        self._outs = [np.zeros(p.shape[0] * p.shape[1]) for p in ep.outputs]
        for k, o in enumerate(self._outs):
            self._res[k] = o.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        getattr(lib, n + "_incref")()
        getattr(lib, n + "_checkout").restype = ctypes.c_int
        self._mem = getattr(lib, n + "_checkout")()

    def __call__(self, *inputs) -> list[np.ndarray]:
        keep = [np.ascontiguousarray(np.ravel(np.asarray(v, float), order="F")) for v in inputs]
        for k, a in enumerate(keep):
            self._arg[k] = a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        flag = self._f(self._arg, self._res, self._iw, self._w, self._mem)
        if flag:
            raise InfeasibleError(f"{self.ep.name} returned {flag}")
        return [o.reshape(p.shape, order="F").copy()
                for o, p in zip(self._outs, self.ep.outputs, strict=True)]


def sanitizer_supported(cc: str) -> bool:
    """Whether ``cc`` links and runs a program with -fsanitize=address,undefined."""
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "t.c"
        src.write_text("int main(void) { return 0; }\n")
        r = subprocess.run([*cc.split(), "-fsanitize=address,undefined", "-o",
                            str(Path(d) / "t"), str(src)], capture_output=True)
        if r.returncode:
            return False
        return subprocess.run([str(Path(d) / "t")], capture_output=True).returncode == 0
