#!/usr/bin/env bash
# DynamO cost-per-collision scaling with N, elastic hard-sphere gas at phi = 0.05.
#
# Usage: scaling.sh [C ...]        (default C values: 7 10 16 29; N = 4 C^3)
#
# For each C:
#   dynamod -m 0 -C C -d RHO -s 1                     (FCC, unit diameter/mass/kT)
#   dynarun config.out.xml.bz2 -c 5N -o equil.xml.bz2   (equilibration, 5N events)
#   dynarun equil.xml.bz2 -c 1 -E                       (load/init/write overhead only)
#   dynarun equil.xml.bz2 -c 1000000 -E                 (the timed run)
# and prints
#   N=<n> collisions_per_s=<1e6/wall> ...
# wall is measured with the shell's clock (date +%s.%N) around the whole dynarun
# process, so it includes reading the bz2 XML, building the event queue and
# writing the final bz2 config. collisions_per_s_net subtracts the wall time of the
# -c 1 run (same load/init/write, one event) to remove that fixed cost.
# DynamO's own "Avg. events/s" comes from its Misc output plugin, which -E turns
# off, so the timed run reports none (printed as n/a); the equilibration run
# (without -E, Misc on, 5N events from the lattice) does print one and is shown as
# dynamo_equil_events_per_s. Set DYNAMO_MISC_RUN=1 to add a second 1e6-event run
# without -E and report DynamO's own rate for it (dynamo_misc_events_per_s).
#
# Environment: DYNAMO_BUILD (required: the build folder), EVENTS (default 1000000),
#   PHI-derived RHO (default 0.0954930 = 6*0.05/pi), LOGDIR (default
#   /tmp/dynamo-scaling-<timestamp>), KEEP_TMP=1 keeps the temp dirs.
set -euo pipefail

BUILD=${DYNAMO_BUILD:?the folder holding the dynamod and dynarun binaries}
DYNAMOD=$BUILD/dynamod
DYNARUN=$BUILD/dynarun
RHO=${RHO:-0.0954930}
EVENTS=${EVENTS:-1000000}
LOGDIR=${LOGDIR:-/tmp/dynamo-scaling-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$LOGDIR"

if [ $# -gt 0 ]; then CS=("$@"); else CS=(7 10 16 29); fi

for x in "$DYNAMOD" "$DYNARUN"; do
  [ -x "$x" ] || { echo "missing $x" >&2; exit 1; }
done

now() { date +%s.%N; }
# run_timed <logfile> <cmd...>: runs cmd, logs stdout+stderr, echoes wall seconds
run_timed() {
  local log=$1; shift
  echo "+ $*" >> "$log"
  local t0 t1
  t0=$(now)
  "$@" >> "$log" 2>&1 || { local rc=$?; echo "FAILED rc=$rc" >> "$log"; echo "FAILED rc=$rc: $* (see $log)" >&2; return 1; }
  t1=$(now)
  awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.6f", b-a}'
}
# last "Avg. events/s" value in a log, or n/a
dyn_rate() {
  local v
  v=$(grep -a -i 'events/s' "$1" | tail -n1 | awk '{print $NF}' || true)
  echo "${v:-n/a}"
}

SUMMARY=$LOGDIR/summary.txt
{
  echo "# $(date -Is) host=$(hostname) rho=$RHO events=$EVENTS"
  echo "# dynarun=$DYNARUN"
  echo "# loadavg at start: $(cat /proc/loadavg)"
} | tee -a "$SUMMARY"

for C in "${CS[@]}"; do
  N=$((4 * C * C * C))
  W=$(mktemp -d "${TMPDIR:-/tmp}/dynamo-scaling-C$C.XXXXXX")
  LOG=$LOGDIR/C$C-N$N      # prefix: .gen.log .equil.log .ovh.log .run.log (.misc.log)
  cd "$W"

  run_timed "$LOG.gen.log" "$DYNAMOD" -m 0 -C "$C" -d "$RHO" -s 1 > /dev/null
  [ -f config.out.xml.bz2 ] || { echo "dynamod produced no config.out.xml.bz2 (see $LOG.gen.log)" >&2; exit 1; }

  EQ=$((5 * N))
  t_eq=$(run_timed "$LOG.equil.log" "$DYNARUN" config.out.xml.bz2 -c "$EQ" -o equil.xml.bz2 --out-data-file equil.out.xml.bz2)
  eq_rate=$(dyn_rate "$LOG.equil.log")
  [ -f equil.xml.bz2 ] || { echo "equilibration wrote no equil.xml.bz2 (see $LOG.equil.log)" >&2; exit 1; }

  t_ovh=$(run_timed "$LOG.ovh.log" "$DYNARUN" equil.xml.bz2 -c 1 -E -o ovh.xml.bz2 --out-data-file ovh.out.xml.bz2)

  t_run=$(run_timed "$LOG.run.log" "$DYNARUN" equil.xml.bz2 -c "$EVENTS" -E -o final.xml.bz2 --out-data-file final.out.xml.bz2)
  run_rate=$(dyn_rate "$LOG.run.log")

  extra=""
  if [ "${DYNAMO_MISC_RUN:-0}" = 1 ]; then
    t_misc=$(run_timed "$LOG.misc.log" "$DYNARUN" equil.xml.bz2 -c "$EVENTS" -o misc.xml.bz2 --out-data-file misc.out.xml.bz2)
    misc_rate=$(dyn_rate "$LOG.misc.log")
    extra=$(awk -v e="$EVENTS" -v t="$t_misc" -v r="$misc_rate" \
      'BEGIN{printf " misc_wall_s=%.3f misc_collisions_per_s=%.4g dynamo_misc_events_per_s=%s", t, e/t, r}')
  fi

  awk -v n="$N" -v e="$EVENTS" -v t="$t_run" -v o="$t_ovh" -v r="$run_rate" \
      -v q="$eq_rate" -v tq="$t_eq" -v x="$extra" 'BEGIN{
    net = (t > o) ? e / (t - o) : 0;
    printf "N=%d collisions_per_s=%.4g wall_s=%.3f overhead_s=%.3f collisions_per_s_net=%.4g dynamo_events_per_s=%s dynamo_equil_events_per_s=%s equil_wall_s=%.3f%s\n",
      n, e / t, t, o, net, r, q, tq, x }' | tee -a "$SUMMARY"

  cd /
  if [ "${KEEP_TMP:-0}" = 1 ]; then echo "# kept $W" | tee -a "$SUMMARY"; else rm -rf "$W"; fi
done
echo "# logs in $LOGDIR" | tee -a "$SUMMARY"
