"""Compiled derivative functions: the same numbers as CasADi's virtual machine, a cache that is
rebuilt when it cannot be trusted, and a plain fallback without a compiler."""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.design import compiled
from oed.design.compiled import CompilationError, compile_function, compiled_functions, find_compiler
from oed.design.multistart import design
from oed.design.problem import DesignProblem

pytestmark = [pytest.mark.skipif(find_compiler() is None, reason="no C compiler on this machine"), pytest.mark.slow]


def _function() -> ca.Function:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p")
    return ca.Function("f", [x, p], [ca.sin(x) * p, ca.dot(x, x) * ca.exp(p)], ["x", "p"], ["y", "s"])


def test_a_compiled_function_equals_the_virtual_machine(tmp_path):
    f = _function()
    g = compile_function(f, find_compiler(), directory=tmp_path)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal()
        for a, b in zip(f(x, p), g(x, p), strict=True):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-14, atol=1e-15)
    assert g.name_in() == ["x", "p"] and g.name_out() == ["y", "s"]


def test_the_cache_is_reused_and_a_corrupt_library_rebuilt(tmp_path):
    f = _function()
    compile_function(f, find_compiler(), directory=tmp_path)
    (library,) = tmp_path.glob("f-*.so")
    stamp = library.stat().st_mtime_ns
    compile_function(f, find_compiler(), directory=tmp_path)
    assert library.stat().st_mtime_ns == stamp  # reused, not rebuilt
    library.write_bytes(b"not a shared library")
    g = compile_function(f, find_compiler(), directory=tmp_path)
    np.testing.assert_allclose(np.asarray(g([0.1, 0.2, 0.3], 2.0)[0]).ravel(), np.sin([0.1, 0.2, 0.3]) * 2.0)
    assert library.read_bytes()[:4] == b"\x7fELF"
    assert not list(tmp_path.glob(".build-*"))  # no build folder left behind


def test_another_function_gets_another_library(tmp_path):
    x = ca.SX.sym("x")
    compile_function(ca.Function("f", [x], [x * 2]), find_compiler(), directory=tmp_path)
    compile_function(ca.Function("f", [x], [x * 3]), find_compiler(), directory=tmp_path)
    assert len(list(tmp_path.glob("f-*.so"))) == 2


def test_without_a_compiler_the_virtual_machine_with_one_notice(monkeypatch, caplog):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("OED_COMPILE", "auto")
    monkeypatch.setattr(compiled, "_noticed", False)
    f = _function()
    with caplog.at_level(logging.WARNING, logger="oed"):
        out = compiled_functions({"a": f, "b": f})
    assert out == {"a": f, "b": f}
    assert sum("no C compiler found" in r.message for r in caplog.records) == 1
    monkeypatch.setenv("OED_COMPILE", "1")
    with pytest.raises(CompilationError, match="OED_COMPILE=1 but no C compiler"):
        compiled_functions({"a": f})


def test_a_compiled_design_is_the_same_design(tmp_path, monkeypatch):
    """The same iterations and λ_min whether Ipopt's constraints and derivatives run compiled or
    in the VM."""
    # without torque rows the node functions are small, so this compiles in seconds
    spec = tiny_spec(JOINT_SPACE, multistart={"starts": 1, "seed": 0},
                     limits={"margin": 0.1, "table_height": 0.2, "torque": False, "torque_rate": False})
    monkeypatch.setenv("OED_CACHE_DIR", str(tmp_path))
    results = {}
    for setting in ("0", "1"):
        monkeypatch.setenv("OED_COMPILE", setting)
        results[setting] = design(spec, problem=DesignProblem(spec)).best
    assert results["1"].iterations == results["0"].iterations
    np.testing.assert_allclose(results["1"].criteria["lambda_min"], results["0"].criteria["lambda_min"],
                               rtol=1e-9)
    # the constraints, their Jacobian and the Hessian of the Lagrangian
    assert sorted(path.name.split("-")[0] for path in tmp_path.glob("nlp_*.so")) == [
        "nlp_constraints", "nlp_hess_l", "nlp_jac_g"]


def test_a_compilation_is_announced_once_and_a_cached_one_not(tmp_path, caplog):
    """The command line shows these lines: a first run of a problem structure waits for the
    compiler, a later one loads the library silently."""
    f = _function()
    with caplog.at_level(logging.INFO, logger="oed.compile"):
        compile_function(f, find_compiler(), directory=tmp_path)
        compile_function(f, find_compiler(), directory=tmp_path)
    messages = [r.getMessage() for r in caplog.records if r.name == "oed.compile"]
    assert len(messages) == 2 and messages[0].startswith("compiling f (") and messages[1].startswith("compiled f in")
