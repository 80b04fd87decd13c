#!/usr/bin/env bash
# foxhunt against the numpy reference of the same model (scripts/reference/fov_greedy.py), on the same
# machine in the same run: the paper's FOV-greedy row, each on one core, timed as whole processes
# (start-up included). Prints both wall times, the speed ratio (and the CPU times and their ratio, which
# a busy machine disturbs less), and both means ± se with their difference in standard errors, which
# shows the two are the same model (their random streams differ, so they agree statistically, not
# trial by trial).
#
# Usage: scripts/bench-vs-numpy.sh [--trials N] [--seed S] [--repeat K] [--foxhunt PATH]
#   --trials N   trials for each side [400]
#   --seed S     seed for both (each uses it in its own generator) [1]
#   --repeat K   run the pair K times, alternating, and report the median ratio [1]
#   --foxhunt P  the binary to time [target/release/foxhunt]; this script builds nothing
# Python: $FOXHUNT_PYTHON, else .venv/bin/python (scripts/test.sh makes it; it needs numpy from
# scripts/requirements-test.txt).
set -euo pipefail
cd "$(dirname "$0")/.."

trials=400
seed=1
repeat=1
foxhunt=target/release/foxhunt
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-2}"; }
need_value() { [ $# -ge 2 ] && [ -n "$2" ] || { echo "bench-vs-numpy: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --trials) need_value "$@"; trials=$2; shift 2 ;;
    --seed) need_value "$@"; seed=$2; shift 2 ;;
    --repeat) need_value "$@"; repeat=$2; shift 2 ;;
    --foxhunt) need_value "$@"; foxhunt=$2; shift 2 ;;
    -h|--help) usage 0 ;;
    *) echo "bench-vs-numpy: unknown argument $1" >&2; usage >&2 ;;
  esac
done
for pair in "trials:$trials" "seed:$seed" "repeat:$repeat"; do
  value=${pair#*:}
  [[ "$value" =~ ^[0-9]+$ ]] || { echo "bench-vs-numpy: --${pair%%:*} must be a whole number, got '$value'" >&2; exit 2; }
done
[ "$trials" -ge 2 ] || { echo "bench-vs-numpy: --trials must be at least 2 (a standard error needs two)" >&2; exit 2; }
[ "$repeat" -ge 1 ] || { echo "bench-vs-numpy: --repeat must be at least 1" >&2; exit 2; }
[ -x "$foxhunt" ] || { echo "bench-vs-numpy: no foxhunt binary at $foxhunt (cargo build --release, or --foxhunt PATH)" >&2; exit 1; }

python=${FOXHUNT_PYTHON:-.venv/bin/python}
if ! "$python" -c "import numpy" 2>/dev/null; then
  echo "bench-vs-numpy: no Python with numpy at $python (scripts/test.sh makes .venv; or pip install -r scripts/requirements-test.txt)" >&2
  exit 1
fi
# One core each: BLAS threads would give numpy a second core that foxhunt (--threads 1) does not use.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Each side's wall, user and system seconds (bash's `time`), into NAME.time.
TIMEFORMAT='%R %U %S'

echo "machine: $(getconf _NPROCESSORS_ONLN) CPUs; load before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "foxhunt: $foxhunt ($("$foxhunt" --version 2>/dev/null || echo 'version unknown')); numpy $("$python" -c 'import numpy; print(numpy.__version__)')"
for k in $(seq 1 "$repeat"); do
  if ! { time "$foxhunt" sim table --preset paper --rows fov-greedy --trials "$trials" --seed "$seed" \
      --threads 1 --format json >"$work/foxhunt-$k.json" 2>"$work/foxhunt-$k.err"; } 2>"$work/foxhunt-$k.time"; then
    echo "bench-vs-numpy: foxhunt failed:" >&2; cat "$work/foxhunt-$k.err" >&2; exit 1
  fi
  if ! { time "$python" scripts/reference/fov_greedy.py --trials "$trials" --seed "$seed" --format json \
      >"$work/numpy-$k.json" 2>"$work/numpy-$k.err"; } 2>"$work/numpy-$k.time"; then
    echo "bench-vs-numpy: the numpy reference failed:" >&2; cat "$work/numpy-$k.err" >&2; exit 1
  fi
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"

"$python" - "$work" "$repeat" <<'EOF'
import json, math, statistics, sys
work, repeat = sys.argv[1], int(sys.argv[2])

def times(name):
    """(wall s, CPU s: user + system) of one timed process."""
    wall_s, user_s, sys_s = map(float, open(f"{work}/{name}.time").read().split()[-3:])
    return wall_s, user_s + sys_s

ratios, cpu_ratios = [], []
for k in range(1, repeat + 1):
    fox = json.load(open(f"{work}/foxhunt-{k}.json"))["rows"][0]
    ref = json.load(open(f"{work}/numpy-{k}.json"))
    (fox_s, fox_cpu_s), (ref_s, ref_cpu_s) = times(f"foxhunt-{k}"), times(f"numpy-{k}")
    ratios.append(ref_s / fox_s)
    cpu_ratios.append(ref_cpu_s / fox_cpu_s)
    diff = fox["mean_s"] - ref["mean_s"]
    se = math.hypot(fox["stderr_s"], ref["stderr_s"])
    print(f"run {k}: {fox['trials']} FOV-greedy trials each, one core each")
    print(f"  foxhunt  wall {fox_s:6.2f} s, CPU {fox_cpu_s:6.2f} s   mean {fox['mean_s']:.2f} ± {fox['stderr_s']:.2f} s, "
          f"median {fox['median_s']:g}, p95 {fox['p95_s']:g}, capped {fox['capped']}, hit rate {fox['hit_rate']:.3f}")
    print(f"  numpy    wall {ref_s:6.2f} s, CPU {ref_cpu_s:6.2f} s   mean {ref['mean_s']:.2f} ± {ref['stderr_s']:.2f} s, "
          f"median {ref['median_s']:g}, p95 {ref['p95_s']:g}, capped {ref['capped']}, hit rate {ref['hit_rate']:.3f}"
          f"  (its trial loop alone {ref['wall_s']:.2f} s)")
    print(f"  foxhunt is {ref_s / fox_s:.1f}x faster in wall time ({ref_cpu_s / fox_cpu_s:.1f}x in CPU time); means differ by {diff:+.2f} s = {diff / se:+.1f} combined se")
if repeat > 1:
    print(f"median ratio over {repeat} runs: {statistics.median(ratios):.1f}x in wall time "
          f"(runs: {', '.join(f'{r:.1f}x' for r in ratios)}), "
          f"{statistics.median(cpu_ratios):.1f}x in CPU time")
EOF
