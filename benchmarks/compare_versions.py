"""Two versions of jpgpe side by side in one process: did an optimisation pay off?

On a shared, noisy machine two separate benchmark runs cannot be compared; two versions
timed in one process with interleaved repeats can. This script imports the jpgpe being
developed (the working tree, or whatever ``import jpgpe`` finds) and the ``jpgpe/``
package of an older commit (extracted with ``git archive`` into a temporary folder under
another package name: jpgpe's imports are relative), and times both on the paper's
protocol (200-D Rastrigin, 100 vmapped runs, one pair per update), both in the working
tree's bare compiled step loop (:func:`jpgpe.loop.steps.bare_loop`), plus evosax's PGPE
when it is installed.

    python -m benchmarks.compare_versions --base d32bbb9            # vs that commit
    python -m benchmarks.compare_versions --base HEAD --quick       # working tree vs HEAD

Ratios are medians of per-repeat ratios of evaluations/s (new / base, and each vs evosax).
"""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

from experiments import paper
from tools import reporting

from benchmarks import common
from benchmarks.bench_evosax import evosax_runs


def import_commit(commit: str):
    """Import ``jpgpe/`` as it was at ``commit`` under the name ``jpgpe_<sha>``.

    ``commit`` may also be a ``.tar`` made by ``git archive <sha> jpgpe > jpgpe-<sha>.tar``,
    for machines that have the working tree but no git history (a copied tree).
    """
    if commit.endswith(".tar"):
        sha, archive = Path(commit).stem.rsplit("-", 1)[-1], Path(commit).read_bytes()
    else:
        sha = subprocess.run(["git", "-C", str(common.ROOT), "rev-parse", "--short", commit],
                             capture_output=True, text=True, check=True).stdout.strip()
        archive = subprocess.run(["git", "-C", str(common.ROOT), "archive", sha, "jpgpe"],
                                 capture_output=True, check=True).stdout
    name = f"jpgpe_{sha}"
    folder = Path(tempfile.mkdtemp(prefix="jpgpe-version-")) / name
    subprocess.run(["tar", "-x", "-C", str(folder.parent)], input=archive, check=True)
    (folder.parent / "jpgpe").rename(folder)
    # imported from its folder as a package of its own (its imports are relative)
    spec = importlib.util.spec_from_file_location(name, folder / "__init__.py",
                                                  submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module, sha


#: learning rates by name: Fig. 2's, or the standard ones (bench_evosax's)
RATES = {"fig2": paper.FIG2_RATES, "standard": paper.STANDARD_RATES}


def make(lib, name, n, rates="fig2"):
    """Strategy ``name`` of the package ``lib`` (this jpgpe or an older one), one pair.

    The constructor is ``lib``'s own (an old version may lack today's options);
    the settings are the paper's (:mod:`experiments.paper`).
    """
    kwargs = dict(num_pairs=1, **paper.rates_for(name, RATES[rates]))
    if name == "SysMPGPE":
        kwargs["num_components"] = paper.NUM_COMPONENTS
    elif name != "PGPE":
        raise ValueError(name)
    return getattr(lib, name)(n, paper.RASTRIGIN_INTERVAL, **kwargs)


def main(argv=None):
    p = common.parser(__doc__)
    p.add_argument("--base", default="HEAD",
                   help="commit to compare with (default HEAD), or a jpgpe-<sha>.tar from git archive")
    p.add_argument("--updates", type=int, default=None, help="updates per timing (default 5000; --quick 200)")
    p.add_argument("--runs", type=int, default=paper.FIGURES["fig2"].runs)
    p.add_argument("--dim", type=int, default=paper.FIGURES["fig2"].num_params)
    p.add_argument("--strategies", default="PGPE,SysMPGPE")
    p.add_argument("--no-evosax", action="store_true")
    p.add_argument("--rates", choices=sorted(RATES), default="fig2",
                   help="learning rates: Fig. 2's (default) or the standard ones of bench_evosax")
    common.add_fitness_option(p)
    args = p.parse_args(argv)
    updates = args.updates or (200 if args.quick else 5000)
    repeats = args.repeats or (3 if args.quick else 7)

    import jax

    import jpgpe
    rastrigin = common.rastrigin_fn(args.fitness)

    base, sha = import_commit(args.base)
    print(f"# new: {Path(jpgpe.__file__).parent}  base: commit {sha}; {args.dim}-D Rastrigin, "
          f"{args.runs} runs, one pair, {updates} updates per timing, {repeats} repeats")
    print("#", common.describe_machine(), flush=True)
    key = jax.random.key(args.seed)
    calls, info = {}, {}
    for i, sname in enumerate(args.strategies.split(",")):
        for label, lib in (("new", jpgpe), (f"base {sha}", base)):
            s = make(lib, sname, args.dim, args.rates)
            calls[f"{sname} {label}"], c = common.compiled_runs(
                s, rastrigin, updates, args.runs, jax.random.fold_in(key, i))
            info[f"{sname} {label}"] = {"compile_s": c}
    if not args.no_evosax:
        try:
            calls["evosax.PGPE"], c = evosax_runs(args.dim, updates, rastrigin, args.runs,
                                                  jax.random.fold_in(key, 99))
            info["evosax.PGPE"] = {"compile_s": c}
        except ImportError:
            print("evosax not installed: compared without it")
    timed = common.interleaved(calls, repeats)
    rows = common.rate_rows(timed, info, args.runs * updates * 2, updates)
    reporting.print_table(rows, ["variant", "compile_s", "median_s", "iqr_s", "us_per_update",
                                 "evals_per_s"], align="right")
    t = {k: st["all_s"] for k, st in timed.items()}
    ratios = {}
    for sname in args.strategies.split(","):
        ratios[f"{sname}: new / base"] = common.paired_ratio(t[f"{sname} base {sha}"], t[f"{sname} new"])
        if "evosax.PGPE" in t:
            ratios[f"{sname} new / evosax PGPE"] = common.paired_ratio(t["evosax.PGPE"], t[f"{sname} new"])
            ratios[f"{sname} base / evosax PGPE"] = common.paired_ratio(t["evosax.PGPE"], t[f"{sname} base {sha}"])
    if "PGPE new" in t and "SysMPGPE new" in t:
        ratios["SysMPGPE new / PGPE new"] = common.paired_ratio(t["PGPE new"], t["SysMPGPE new"])
    common.print_ratios(ratios, width=34)
    path = common.write_json("compare_versions", {
        "config": {"base_commit": sha, "num_params": args.dim, "num_runs": args.runs,
                   "updates_per_timing": updates, "repeats": repeats, "quick": args.quick, "fitness": args.fitness,
                   "rates": dict(RATES[args.rates])},
        "rows": rows, "ratios": ratios}, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
