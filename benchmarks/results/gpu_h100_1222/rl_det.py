import sys
from jpgpe.loop import programs
if sys.argv[1] == "off":
    programs.COMPILER_OPTIONS = {}
print("# COMPILER_OPTIONS", programs.COMPILER_OPTIONS, flush=True)
from benchmarks import bench_rl
bench_rl.main(sys.argv[2:])
