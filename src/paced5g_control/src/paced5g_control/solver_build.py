"""Build the optimizer that parameters describe, and the ``--build`` command that precompiles it.

The optimizer node and ``python -m paced5g_control.solver_build --build DIR FILES...`` (run at
image build and by scripts/setup.sh) both construct the NmpcOptimizer here, so that the cache
key they compute is the same and the pod finds the library the image compiled. This sits above
solver_guard and solver_cache (it imports both); neither imports it.
"""
import argparse
import time

from paced5g_control.params import ModelParams, NmpcConfig, OptimizerConfig, typed
from paced5g_control.solver_cache import SolverCache
from paced5g_control.solver_guard import NmpcOptimizer


def optimizer_from_params(opt_params, nmpc_params, model_params, cache_dir=None):
    """The NmpcOptimizer that the ``optimizer``, ``nmpc`` and ``uav_model`` sections describe
    (typed sets or plain mappings; unknown keys are an error)."""
    opt = typed(OptimizerConfig, opt_params)
    cache = SolverCache(cache_dir or opt.cache_dir or None, compiler=opt.compiler, flags=tuple(opt.compiler_flags))
    return NmpcOptimizer(typed(NmpcConfig, nmpc_params), typed(ModelParams, model_params), opt.solver,
                         opt.options(), cache)


def main(argv=None):
    """``python -m paced5g_control.solver_build --build DIR model.yaml nmpc.yaml optimizer.yaml [--all]``

    Compiles the solver that config files describe into DIR, exactly as the optimizer node
    would build it (same key), e.g. at image build time; ``--all`` every code-generated solver.
    The files must hold the optimizer node's sections (config_files.NODE_SECTIONS) and no other.
    """
    from paced5g_control.config_files import NODE_SECTIONS, load_file

    ap = argparse.ArgumentParser(description=main.__doc__.split("\n")[0])
    ap.add_argument("--build", metavar="DIR", required=True, help="cache directory to fill")
    ap.add_argument("files", nargs="+", help="YAML files with uav_model, nmpc and optimizer (the launch root)")
    ap.add_argument("--all", action="store_true", help="every solver with codegen, not only optimizer.solver")
    args = ap.parse_args(argv)
    params = {}
    for path in args.files:
        params.update(load_file(path))
    wanted = set(NODE_SECTIONS["optimizer"])
    if set(params) != wanted:
        ap.error("the files hold the sections %s; the optimizer needs exactly %s" % (sorted(params), sorted(wanted)))
    opt_params = OptimizerConfig.from_dict(params.get("optimizer"))
    names = [opt_params.solver]
    if args.all:
        names = [n for n in opt_params.solvers if getattr(opt_params.options(n), "codegen", False)]
    for name in names:
        t0 = time.monotonic()
        opt = optimizer_from_params(dict(opt_params.to_dict(), solver=name), params.get("nmpc"),
                                    params.get("uav_model"), cache_dir=args.build)
        hit = opt.backend.cache_hit
        print("%s: %s in %.1f s (%s)" % (name, "interpreted, nothing to build" if hit is None else
                                         ("already cached" if hit else "compiled"), time.monotonic() - t0,
                                         opt.backend.cache.directory))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
