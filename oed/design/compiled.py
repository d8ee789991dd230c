"""The NLP's constraint and derivative functions compiled to machine code, cached per machine.

CasADi evaluates a ``casadi.Function`` in its virtual machine; for the Panda designs that is
most of a start's time (the Hessian of the Lagrangian and the constraint Jacobian, node by node).
Here such a function is written out as C by CasADi's code generator, compiled once with the
system's C compiler into a shared library, kept in a cache folder, and loaded back as a CasADi
external. The result is the same function: the tests compare both.

The cache key is a hash of the generated code, the compiler and its flags, and CasADi's
version, so a changed problem, compiler or CasADi never reuses another's library. A library is
written under a temporary name and moved in place, so a crash leaves no half-written file; one
that fails to load (corrupt, or built for another machine) is rebuilt, never trusted.

Settings (environment): ``OED_COMPILE`` = ``auto`` (default: compile when a compiler is found),
``1`` (compile; a missing compiler is an error) or ``0`` (the virtual machine);
``OED_CACHE_DIR`` (default ``$XDG_CACHE_HOME/oed`` or ``~/.cache/oed``); ``CC`` (default
``cc``, then ``gcc``, then ``clang``).

Numeric only: it takes built functions and returns functions.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from oed.errors import OedError

log = logging.getLogger("oed")
#: Where a compilation is announced (INFO): the command line shows it, a library caller may.
progress_log = logging.getLogger("oed.compile")

#: -O1: on panda_com's Hessian of the Lagrangian, 12× faster than the virtual machine for 13 s
#: of compilation (-O0: 5× for 4.5 s; measured on 2 cores, under load).
COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")

_noticed = False


class CompilationError(OedError):
    """The C compiler failed, or OED_COMPILE asks for it and none is found."""


@dataclass(frozen=True)
class Compiler:
    path: str
    flags: tuple[str, ...] = COMPILER_FLAGS

    def identity(self) -> str:
        """The compiler's own version line, so that another compiler means another library."""
        try:
            out = subprocess.run([self.path, "--version"], capture_output=True, text=True, timeout=30)
            return out.stdout.splitlines()[0] if out.stdout else self.path
        except (OSError, subprocess.SubprocessError):
            return self.path


def mode() -> str:
    """``OED_COMPILE``: auto, 1 or 0."""
    value = os.environ.get("OED_COMPILE", "auto").strip().lower()
    if value not in ("auto", "1", "0"):
        raise OedError(f"OED_COMPILE: expected auto, 1 or 0, got {value!r}")
    return value


def find_compiler() -> Compiler | None:
    """The C compiler to use: ``$CC``, else cc, gcc or clang on the PATH; None if none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return Compiler(path)
    return None


def cache_dir() -> Path:
    """Where compiled libraries are kept (created when first used)."""
    if os.environ.get("OED_CACHE_DIR"):
        return Path(os.environ["OED_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "oed"


def compiled_functions(functions: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """``functions`` compiled (in parallel, from the cache when there), or as they are when
    compilation is off or no compiler is found (one notice in the log)."""
    setting = mode()
    if setting == "0" or not functions:
        return dict(functions)
    compiler = find_compiler()
    if compiler is None:
        if setting == "1":
            raise CompilationError("OED_COMPILE=1 but no C compiler was found (set CC, or install gcc); "
                                   "OED_COMPILE=0 evaluates in CasADi's virtual machine instead")
        global _noticed
        if not _noticed:
            log.warning("no C compiler found: the derivatives are evaluated in CasADi's virtual machine "
                        "(same result, slower; set CC or install gcc to compile them)")
            _noticed = True
        return dict(functions)
    identity = compiler.identity()
    with ThreadPoolExecutor(max_workers=max(1, min(len(functions), os.cpu_count() or 1))) as pool:
        futures = {key: pool.submit(compile_function, f, compiler, identity) for key, f in functions.items()}
        return {key: future.result() for key, future in futures.items()}


def compiled_nlp(nlp: dict, derivatives: dict[str, ca.Function]) -> tuple[dict, dict]:
    """An NLP whose constraints and derivatives are compiled (:func:`compiled_functions`).

    ``nlp``: CasADi's ``{"x", "p", "f", "g"}`` (MX); ``derivatives``: nlpsol options that are
    functions (``jac_g``, ``hess_lag``). Returns the NLP with ``g`` evaluated by the compiled
    function, and the options to add: the compiled derivatives, and no ``nlp_grad`` (CasADi would
    build it by differentiating ``g``, which an external cannot be; it only serves ``lam_p``,
    which the design does not read). Ipopt evaluates ``g`` at every trial point of its line
    search (about four per iteration on the Panda designs), so in the virtual machine the
    constraints cost about as much as the Hessian."""
    x, p = nlp["x"], nlp["p"]
    functions = compiled_functions({**derivatives, "g": ca.Function("nlp_constraints", [x, p], [nlp["g"]])})
    constraints = functions.pop("g")
    return {**nlp, "g": constraints(x, p)}, {**functions, "calc_lam_p": False, "no_nlp_grad": True}


def compile_function(function: ca.Function, compiler: Compiler, identity: str | None = None,
                     directory: Path | None = None) -> ca.Function:
    """``function`` as a compiled CasADi external with the same inputs and outputs."""
    directory = cache_dir() if directory is None else directory
    directory.mkdir(parents=True, exist_ok=True)
    name = function.name()
    with tempfile.TemporaryDirectory(dir=directory, prefix=".build-") as build:
        source = Path(build) / f"{name}.c"
        generator = ca.CodeGenerator(source.name, {"with_header": False})
        generator.add(function)
        generator.generate(build + os.sep)
        code = source.read_bytes()
        key = hashlib.sha256(b"\0".join([
            code, " ".join(compiler.flags).encode(), (identity or compiler.identity()).encode(),
            ca.__version__.encode()])).hexdigest()[:24]
        library = directory / f"{name}-{key}.so"
        loaded = _load(name, library, function)
        if loaded is not None:
            return loaded
        progress_log.info("compiling %s (%.1f MB of C, once per problem structure; cached in %s) …",
                          name, len(code) / 1e6, directory)
        started = time.perf_counter()
        built = Path(build) / library.name
        result = subprocess.run([compiler.path, *compiler.flags, "-o", str(built), str(source)],
                                capture_output=True, text=True)
        if result.returncode != 0:
            message = (result.stderr.strip().splitlines() or ["no message"])[-1]
            raise CompilationError(f"compiling {name} with {compiler.path} failed: {message} "
                                   "(OED_COMPILE=0 evaluates in CasADi's virtual machine instead)")
        os.replace(built, library)
        progress_log.info("compiled %s in %.0f s", name, time.perf_counter() - started)
    loaded = _load(name, library, function)
    if loaded is None:
        raise CompilationError(f"{library}: a library just compiled does not load "
                               "(OED_COMPILE=0 evaluates in CasADi's virtual machine instead)")
    return loaded


def _load(name: str, library: Path, reference: ca.Function) -> ca.Function | None:
    """The external in ``library`` if it loads and has ``reference``'s signature, else None (and
    a library that does not is removed, to be rebuilt)."""
    if not library.is_file():
        return None
    try:
        external = ca.external(name, str(library))
    except RuntimeError:
        external = None
    if external is not None and _same_signature(external, reference):
        return external
    log.info("rebuilding %s: the cached library does not load or does not match", library.name)
    library.unlink(missing_ok=True)
    return None


def _same_signature(a: ca.Function, b: ca.Function) -> bool:
    return (a.n_in() == b.n_in() and a.n_out() == b.n_out()
            and all(a.sparsity_in(i) == b.sparsity_in(i) for i in range(a.n_in()))
            and all(a.sparsity_out(i) == b.sparsity_out(i) for i in range(a.n_out())))
