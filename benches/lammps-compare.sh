#!/usr/bin/env bash
# benches/lammps-compare.sh - granlab against LAMMPS on the same benchmark scenes.
#
# What it measures
#   For each scene, granlab prepares the settled bed, writes it as a LAMMPS data
#   file (--export-lammps) and times S steps; then LAMMPS (Debian's build, MPI)
#   reads that same file and times the same S steps with the same contact model
#   (Hertz-Mindlin, tsuji damping, frictionless cylinder R = 25 mm, frictional
#   floor, gravity, dt = 5e-6 s; decks in benches/lammps/). Both start from the
#   identical configuration. Printed per scene:
#     throughput  sphere-steps/s = spheres * steps / timed wall time
#                 (granlab: its own figure; LAMMPS: from its "Loop time" line,
#                 which excludes setup), and the ratio granlab / LAMMPS;
#     contacts    sphere-sphere contacts per sphere at the end of each run
#                 (for clumps: between different clumps only), a check that both
#                 codes simulated the same packing.
#   granlab runs with --threads N and LAMMPS with mpirun -np N (N = THREADS, 2 by
#   default), one code after the other, so they never share the cores.
#
# How to run (from anywhere; paths are relative to the repository root)
#   benches/lammps-compare.sh                     # both scenes: spheres-20k, z-1000
#   benches/lammps-compare.sh z-1000              # one scene
#   SPHERES_STEPS=5000 CLUMPS_STEPS=2000 benches/lammps-compare.sh
#
#   If `lmp` or `mpirun` is missing it installs Debian's packages `lammps` and
#   `openmpi-bin` with apt-get (needs root or sudo). It builds granlab with
#   `cargo build --release` first.
#
# Environment (all optional)
#   SPHERES_STEPS  steps for sphere scenes (default 20000)
#   CLUMPS_STEPS   steps for clump scenes (default 10000)
#   STEPS          steps for every scene (overrides the two above)
#   THREADS        granlab --threads and LAMMPS MPI ranks (default 2)
#   WORK_DIR       data files, logs and results (default target/lammps-compare)
#   GRANLAB        granlab binary (default target/release/granlab)
#   SKIP_BUILD=1   do not run cargo build
#   LMP, MPIRUN    LAMMPS and mpirun executables (default lmp, mpirun)
#   MPIRUN_ARGS    extra mpirun arguments
#   LAMMPS_ARGS    extra lmp arguments, e.g. "-var E 1e9 -var dt 5e-7"
#
# Output: a table on stdout, also saved as WORK_DIR/summary.txt and
# WORK_DIR/results.tsv; per-scene logs WORK_DIR/granlab.SCENE.log and
# WORK_DIR/lammps.SCENE.log; the shared initial state WORK_DIR/data.SCENE.lmp.
set -euo pipefail

usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

scenes=()
for arg in "$@"; do
  case "$arg" in
    -h|--help) usage; exit 0 ;;
    -*) echo "unknown option: $arg (try --help)" >&2; exit 2 ;;
    *) scenes+=("$arg") ;;
  esac
done
[ ${#scenes[@]} -gt 0 ] || scenes=(spheres-20k z-1000)

THREADS="${THREADS:-2}"
WORK_DIR="${WORK_DIR:-target/lammps-compare}"
GRANLAB="${GRANLAB:-target/release/granlab}"
LMP="${LMP:-lmp}"
MPIRUN="${MPIRUN:-mpirun}"
read -r -a mpirun_extra <<< "${MPIRUN_ARGS:-}"
read -r -a lammps_extra <<< "${LAMMPS_ARGS:-}"

# deck and default step count of each scene
deck_for() {
  case "$1" in
    spheres-*|sphere-*) echo in.spheres ;;
    z-*|u-*|*clump*)    echo in.clumps ;;
    *) echo "no LAMMPS deck for scene '$1' (known: spheres-*, z-*)" >&2; return 1 ;;
  esac
}
steps_for() {
  if [ -n "${STEPS:-}" ]; then echo "$STEPS"; return; fi
  case "$(deck_for "$1")" in
    in.spheres) echo "${SPHERES_STEPS:-20000}" ;;
    in.clumps)  echo "${CLUMPS_STEPS:-10000}" ;;
  esac
}
for s in "${scenes[@]}"; do deck_for "$s" > /dev/null; done

# --- LAMMPS and MPI ---------------------------------------------------------
apt_updated=0
apt_install() {
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo > /dev/null || { echo "need root (or sudo) to install: $*" >&2; exit 1; }
    sudo=(sudo)
  fi
  if [ "$apt_updated" -eq 0 ]; then "${sudo[@]}" apt-get update; apt_updated=1; fi
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "$@"
}
if ! command -v "$LMP" > /dev/null || ! command -v "$MPIRUN" > /dev/null; then
  echo "== installing LAMMPS and Open MPI (Debian packages lammps, openmpi-bin)"
  apt_install lammps openmpi-bin
fi
command -v "$LMP" > /dev/null || { echo "LAMMPS executable '$LMP' not found" >&2; exit 1; }
command -v "$MPIRUN" > /dev/null || { echo "'$MPIRUN' not found" >&2; exit 1; }

# Open MPI refuses to start as root unless told; one OpenMP thread per rank
if [ "$(id -u)" -eq 0 ]; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
ncpu="$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2> /dev/null || echo 1)"   # nproc obeys OMP_*
export OMP_NUM_THREADS=1
if [ "$THREADS" -gt "$ncpu" ]; then
  echo "warning: THREADS=$THREADS > $ncpu cores; timings will be oversubscribed" >&2
  mpirun_extra+=(--oversubscribe)
fi

# --- granlab ------------------------------------------------------------------
if [ "${SKIP_BUILD:-0}" != 1 ]; then
  echo "== cargo build --release"
  cargo build --release
fi
[ -x "$GRANLAB" ] || { echo "granlab binary '$GRANLAB' not found or not executable" >&2; exit 1; }

mkdir -p "$WORK_DIR"
WORK_ABS="$(cd "$WORK_DIR" && pwd)"
GRANLAB_ABS="$(cd "$(dirname "$GRANLAB")" && pwd)/$(basename "$GRANLAB")"

# warn when something else is using the CPUs (timings would be disturbed)
busy_check() {
  local a b
  read -r -a a < /proc/stat || return 0
  sleep 1
  read -r -a b < /proc/stat || return 0
  local idle=$(( (b[4] + b[5]) - (a[4] + a[5]) )) total=0 i
  for i in 1 2 3 4 5 6 7 8; do total=$(( total + b[i] - a[i] )); done
  [ "$total" -gt 0 ] || return 0
  local busy=$(( 100 - 100 * idle / total ))
  if [ "$busy" -gt 20 ]; then
    echo "warning: CPUs ${busy}% busy before the $1 run; its timing may be disturbed" >&2
    echo "# warning: CPUs ${busy}% busy before the $1 run" >> "$WORK_ABS/summary.head"
  fi
}

# value of KEY in a line of key=value words
kv() { awk -v k="$1" '{ for (i = 1; i <= NF; i++) if (index($i, k "=") == 1) { print substr($i, length(k) + 2); exit } }' <<< "$2"; }
need() { [ -n "$2" ] || { echo "could not parse $1 (see $3)" >&2; exit 1; }; }
calc() { awk "BEGIN { printf \"$1\", $2 }"; }

{
  echo "# granlab vs LAMMPS, $(date -u '+%Y-%m-%d %H:%M:%S UTC'), $ncpu cores, THREADS=$THREADS"
  echo "# granlab $(git -C "$ROOT" rev-parse --short HEAD 2> /dev/null || echo '(no commit)'); $("$LMP" -h 2> /dev/null | awk 'NF { print; exit }' | sed 's/^ *//')"
} > "$WORK_ABS/summary.head"
printf 'scene\tspheres\tsteps\tgranlab_wall_s\tgranlab_sphere_steps_per_s\tlammps_wall_s\tlammps_sphere_steps_per_s\tratio\tgranlab_contacts_per_sphere\tlammps_contacts_per_sphere\n' \
  > "$WORK_ABS/results.tsv"

for scene in "${scenes[@]}"; do
  deck="$(deck_for "$scene")"
  steps="$(steps_for "$scene")"
  data="data.$scene.lmp"
  glog="$WORK_ABS/granlab.$scene.log"
  llog="$WORK_ABS/lammps.$scene.log"
  rm -f "$WORK_ABS/$data"

  busy_check "granlab $scene"
  echo "== $scene: granlab bench, $steps steps, $THREADS threads (log: $WORK_DIR/granlab.$scene.log)"
  if ! "$GRANLAB_ABS" bench --scene "$scene" --threads "$THREADS" --steps "$steps" \
        --export-lammps "$WORK_ABS/$data" > "$glog" 2>&1; then
    tail -n 20 "$glog" >&2; echo "granlab failed on $scene" >&2; exit 1
  fi
  glast="$(awk 'NF { prev = last; last = $0 } END { print last }' "$glog")"
  gprev="$(awk 'NF { prev = last; last = $0 } END { print prev }' "$glog")"
  g_n="$(kv spheres "$glast")";  need "granlab spheres" "$g_n" "$glog"
  g_steps="$(kv steps "$glast")"; need "granlab steps" "$g_steps" "$glog"
  g_wall="$(kv wall_s "$glast")"; need "granlab wall_s" "$g_wall" "$glog"
  g_ssps="$(kv sphere_steps_per_s "$glast")"; need "granlab sphere_steps_per_s" "$g_ssps" "$glog"
  g_cps="$(kv contacts_per_sphere "$gprev")"; need "granlab contacts_per_sphere" "$g_cps" "$glog"
  [ -s "$WORK_ABS/$data" ] || { echo "granlab did not write $WORK_DIR/$data" >&2; exit 1; }

  busy_check "LAMMPS $scene"
  echo "== $scene: LAMMPS $deck, $steps steps, $THREADS MPI ranks (log: $WORK_DIR/lammps.$scene.log)"
  if ! (cd "$WORK_ABS" && "$MPIRUN" -np "$THREADS" "${mpirun_extra[@]}" "$LMP" -nocite -log none \
          -in "$ROOT/benches/lammps/$deck" -var data "$data" -var nrun "$steps" "${lammps_extra[@]}") \
          > "$llog" 2>&1; then
    grep -E 'ERROR|error' "$llog" | head -n 5 >&2 || true
    echo "LAMMPS failed on $scene (see $llog)" >&2; exit 1
  fi
  # "Loop time of 38.5 on 2 procs for 20000 steps with 20000 atoms"
  loop="$(grep -E '^Loop time of ' "$llog" | tail -n 1 || true)"
  need "LAMMPS 'Loop time' line" "$loop" "$llog"
  read -r l_wall l_steps l_n <<< "$(awk '{ print $4, $9, $12 }' <<< "$loop")"
  # "97.7% CPU use with 2 MPI tasks x 1 OpenMP threads": well below 100% means the cores were shared
  l_cpu="$(awk '/% CPU use with/ { v = $1 } END { sub(/%/, "", v); print v }' "$llog")"
  if [ -n "$l_cpu" ] && awk -v c="$l_cpu" 'BEGIN { exit !(c < 90) }'; then
    echo "warning: $scene: LAMMPS ran at ${l_cpu}% CPU use; something else was using the cores" >&2
    echo "# warning: $scene: LAMMPS ${l_cpu}% CPU use (timing disturbed)" >> "$WORK_ABS/summary.head"
  fi
  cline="$(grep -E '^granlab-compare: ' "$llog" | tail -n 1 || true)"
  l_cps="$(kv contacts_per_sphere "$cline")"; need "LAMMPS contacts line" "$l_cps" "$llog"

  [ "$g_n" = "$l_n" ] || echo "warning: $scene: granlab has $g_n spheres, LAMMPS read $l_n atoms" >&2
  [ "$g_steps" = "$l_steps" ] || echo "warning: $scene: granlab ran $g_steps steps, LAMMPS $l_steps" >&2

  l_ssps="$(calc '%.4g' "$l_n * $l_steps / $l_wall")"
  ratio="$(calc '%.3f' "$g_ssps / $l_ssps")"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$scene" "$g_n" "$g_steps" "$g_wall" "$g_ssps" \
    "$l_wall" "$l_ssps" "$ratio" "$g_cps" "$l_cps" >> "$WORK_ABS/results.tsv"
done

{
  cat "$WORK_ABS/summary.head"
  awk -F'\t' '
    NR == 1 {
      printf "%-12s %8s %7s | %9s %12s | %9s %12s | %8s | %9s %9s\n", "scene", "spheres", "steps",
        "granlab_s", "granlab_ss/s", "lammps_s", "lammps_ss/s", "g/L", "cps_gran", "cps_lmp"
      next }
    { printf "%-12s %8d %7d | %9.2f %12.4g | %9.2f %12.4g | %8.3f | %9.4f %9.4f\n",
        $1, $2, $3, $4, $5, $6, $7, $8, $9, $10 }' "$WORK_ABS/results.tsv"
  echo "# ss/s = sphere-steps/s; g/L = granlab / LAMMPS throughput; cps = sphere-sphere contacts per sphere at the end"
} | tee "$WORK_ABS/summary.txt"
rm -f "$WORK_ABS/summary.head"
