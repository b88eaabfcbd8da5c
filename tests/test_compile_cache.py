"""``--compile-cache DIR``: a second process with the same folder loads its programs.

Each probe is a fresh interpreter that parses a figure's command line with
``--compile-cache`` (``experiments.lib.cli.parse_args``), compiles one program and reports
JAX's compilation-cache events: the first misses and writes an entry, the second hits.
"""
import json
import subprocess
import sys
from pathlib import Path

from experiments import reproduce

REPO = Path(__file__).resolve().parent.parent

PROBE = """
import json, sys, jax, jax.numpy as jnp
from experiments.lib import cli
events = []
jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
parser = cli.make_parser("probe", module="probe", runs=1, evaluations=10)
cli.parse_args(parser, ["--compile-cache", sys.argv[1], "--out", sys.argv[2]])
jax.jit(lambda x: jnp.sin(x) * 3.0 + 1.0)(jnp.ones(7)).block_until_ready()
print(json.dumps(sorted({e.rsplit("/", 1)[-1] for e in events if "compilation_cache" in e})))
"""


def _probe(cache: Path, out: Path) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", PROBE, str(cache), str(out)], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_second_process_loads_from_the_cache(tmp_path):
    cache = tmp_path / "xla"
    first = _probe(cache, tmp_path / "out")
    assert "cache_misses" in first and "cache_hits" not in first
    assert any(cache.iterdir())
    second = _probe(cache, tmp_path / "out")
    assert "cache_hits" in second and "cache_misses" not in second


def test_without_the_option_the_setting_is_left_alone(tmp_path):
    import jax
    from experiments.lib import cli

    before = jax.config.jax_compilation_cache_dir
    cli.parse_args(cli.make_parser("probe", module="probe", runs=1, evaluations=10),
                   ["--out", str(tmp_path)])
    assert jax.config.jax_compilation_cache_dir == before


def test_reproduce_takes_the_option(tmp_path):
    args = reproduce.build_parser().parse_args(["--compile-cache", str(tmp_path)])
    assert args.compile_cache == tmp_path
