"""Compiled solvers are cached on disk under a key that changes with the problem."""
import os
import shutil

import numpy as np
import pytest

pytest.importorskip("casadi")

from paced5g_control.params import ModelParams, NmpcConfig  # noqa: E402
from paced5g_control.solver_cache import SolverCache, default_cache_dir  # noqa: E402
from paced5g_control.solvers import make_solver  # noqa: E402

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
SMALL = NmpcConfig(horizon=3)


def key_of(cfg, model=None, solver="rti_hpipm", options=None, cache=None):
    b = make_solver(solver, cfg, model or ModelParams(), options)
    return (cache or SolverCache("/nonexistent")).key("same source", b.description())


def test_key_changes_with_every_problem_parameter():
    base = key_of(SMALL)
    assert key_of(NmpcConfig(horizon=3)) == base                      # same problem, same key
    changed = [NmpcConfig(horizon=4), NmpcConfig(horizon=3, Ts=0.04),
               NmpcConfig(horizon=3, Q_x=(41.0,) + SMALL.Q_x[1:]), NmpcConfig(horizon=3, Q_du=(20.0, 8.0, 9.0)),
               NmpcConfig(horizon=3, Q_u=(10.0, 1.0, 2.0)), NmpcConfig(horizon=3, r_s=0.25),
               NmpcConfig(horizon=3, r_d=0.05), NmpcConfig(horizon=3, dphi_max=0.2),
               NmpcConfig(horizon=3, thrust_max_pwm=55000), NmpcConfig(horizon=3, slack_l1=1.0),
               NmpcConfig(horizon=3, integrator="euler"), NmpcConfig(horizon=3, input_reference="feedforward"),
               NmpcConfig(horizon=3, max_obstacles=1), NmpcConfig(horizon=3, max_obstacles=4)]
    keys = [key_of(c) for c in changed]
    keys.append(key_of(SMALL, ModelParams(mass=0.03)))
    keys.append(key_of(SMALL, ModelParams(drag=(0.2, 0.23, 0.1))))
    keys.append(key_of(SMALL, solver="ipopt"))
    keys.append(key_of(SMALL, options={"regularisation": 1e-6}))
    keys.append(key_of(SMALL, cache=SolverCache("/nonexistent", flags=("-O2",))))
    assert base not in keys and len(set(keys)) == len(keys)
    c = SolverCache("/nonexistent")
    assert c.key("a", {"x": 1}) != c.key("b", {"x": 1})               # the generated code counts too
    # run-time settings do not force a recompilation
    assert key_of(SMALL, options={"iterations": 3, "hpipm": {"iter_max": 20}}) == base
    assert key_of(SMALL, solver="ipopt", options={"ipopt": {"tol": 1e-3}}) == key_of(SMALL, solver="ipopt")


@needs_gcc
def test_compiled_once_then_loaded_and_equal_to_the_interpreted_solver(tmp_path):
    cache = SolverCache(str(tmp_path))
    a = make_solver("rti_hpipm", SMALL, ModelParams(), {"codegen": True}, cache)
    assert a.cache_hit is False and cache.misses == 1
    libs = [f for f in os.listdir(str(tmp_path)) if f.endswith(".so")]
    assert len(libs) == 1
    mtime = os.path.getmtime(os.path.join(str(tmp_path), libs[0]))
    b = make_solver("rti_hpipm", SMALL, ModelParams(), {"codegen": True}, cache)
    assert b.cache_hit is True and cache.hits == 1 and cache.misses == 1
    assert os.path.getmtime(os.path.join(str(tmp_path), libs[0])) >= mtime
    interp = make_solver("rti_hpipm", SMALL, ModelParams(), {"codegen": False})
    x0 = np.array([0.1, 0.9, 0.7, 0.2, 0.0, 0.0, 0.0, 0.0])
    ref = np.tile([0.0, 1.0, 0.8, 0, 0, 0, 0, 0], (4, 1))
    p = interp.problem.pack_params(x0, ModelParams().hover_input(), ref, np.tile(ModelParams().hover_input(), (3, 1)),
                                   np.full((4, 3), 1e3), False)
    ra, rb = b.solve(x0, ModelParams().hover_input(), p), interp.solve(x0, ModelParams().hover_input(), p)
    np.testing.assert_allclose(ra.U, rb.U, atol=1e-10)
    # a different problem compiles a second library next to the first
    make_solver("rti_hpipm", NmpcConfig(horizon=3, r_s=0.3), ModelParams(), {"codegen": True}, cache)
    assert cache.misses == 2 and len([f for f in os.listdir(str(tmp_path)) if f.endswith(".so")]) == 2
    assert not [f for f in os.listdir(str(tmp_path)) if not f.endswith(".so")]   # no temporary left over


def test_compiler_failure_is_a_clear_error(tmp_path):
    cache = SolverCache(str(tmp_path), compiler="false-compiler-that-does-not-exist")
    with pytest.raises(RuntimeError, match="compiling rti_hpipm failed"):
        make_solver("rti_hpipm", SMALL, ModelParams(), {"codegen": True}, cache)


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("PACED5G_SOLVER_CACHE", str(tmp_path))
    assert default_cache_dir() == str(tmp_path)
    monkeypatch.delenv("PACED5G_SOLVER_CACHE")
    monkeypatch.setenv("PACED5G_ROOT", str(tmp_path))
    assert default_cache_dir() == os.path.join(str(tmp_path), ".paced5g", "solver_cache")


def test_defaults_spelt_out_give_the_same_key():
    assert key_of(SMALL, options={"regularisation": 1e-8}) == key_of(SMALL)


@needs_gcc
def test_build_entry_point_fills_the_cache_the_optimizer_then_hits(tmp_path, capsys):
    yaml = pytest.importorskip("yaml")
    from paced5g_control.solver_build import main, optimizer_from_params

    params = {"uav_model": {"mass": 0.027}, "nmpc": {"horizon": 3},
              "optimizer": {"solver": "rti_hpipm", "solvers": {"rti_hpipm": {"codegen": True, "iterations": 1}}}}
    cfg = tmp_path / "optimizer.yaml"
    cfg.write_text(yaml.safe_dump(params))
    cache = str(tmp_path / "cache")
    assert main(["--build", cache, str(cfg)]) == 0
    assert "rti_hpipm: compiled" in capsys.readouterr().out
    assert main(["--build", cache, str(cfg)]) == 0
    assert "rti_hpipm: already cached" in capsys.readouterr().out
    opt = optimizer_from_params(params["optimizer"], params["nmpc"], params["uav_model"], cache_dir=cache)
    assert opt.backend.cache_hit is True
    # a hit creates nothing in the cache (it may be a read-only image layer)
    before = sorted(os.listdir(cache))
    assert len(before) == 1 and before[0].endswith(".so")
    optimizer_from_params(params["optimizer"], params["nmpc"], params["uav_model"], cache_dir=cache)
    assert sorted(os.listdir(cache)) == before
    with pytest.raises(ValueError, match="unknown parameter"):
        optimizer_from_params({"solverr": "x"}, {}, {})


@needs_gcc
def test_a_keyed_source_is_generated_only_on_a_miss(tmp_path):
    calls = []

    def generate(path):
        calls.append(path)
        with open(path, "w") as f:
            f.write("int p5_answer(void) { return 42; }\n")

    cache = SolverCache(str(tmp_path))
    path, key, hit = cache.library("t", generate, {"n": 1}, source=b"what the C is made from")
    assert not hit and len(calls) == 1 and os.path.exists(path)
    again = cache.library("t", generate, {"n": 1}, source=b"what the C is made from")
    assert again == (path, key, True) and len(calls) == 1          # a hit generates nothing
    other = cache.library("t", generate, {"n": 1}, source=b"something else")
    assert other[1] != key and not other[2] and len(calls) == 2
