#!/usr/bin/env bash
# `rangeflow submit --slurm` on a real single-node Slurm cluster started here (munged, slurmctld,
# slurmd on localhost, slurm.conf and every state directory in a temporary directory, torn down
# at the end): graphs/parthenon.yaml on 6 small scans as 3 + 4 + 1 tasks writes the bytes of a
# local run; then, on a second work directory, one voxels task is cancelled mid-run (scancel, as
# soon as its journal segment holds a voxel), `submit` again submits only that task and the
# final part, the task merges only the voxels it had not journaled, and the bytes still match.
#
# The grid is 2.1 m voxels (18 x 10 x 6), not the graph's 4.2 m: voxels task 2 then merges 117
# voxels, each journaled once its checkpoint is durable, so scancel at its first record leaves
# most of them to do (21 were journaled when it landed here).
#
# Exit 77 (ctest: SKIPPED) with the reason when Slurm cannot run here: not root, not installed
# (.ci/install-deps installs slurm-wlm and munge), or the daemons do not come up.
#
#   bash tests/cli/slurm_parts_test.sh BUILD/engine/cli/rangeflow SOURCE_DIR
set -uo pipefail
RF=$1
SRC=$2
skip() { echo "SKIPPED: $*"; exit 77; }
fail() { echo "FAILED: $*"; exit 1; }

[ "$(id -u)" -eq 0 ] || skip "the test cluster runs its daemons as root; this is uid $(id -u)"
for tool in munged mungekey slurmctld slurmd sbatch squeue scancel sinfo; do
  command -v "$tool" >/dev/null || skip "$tool is not installed (bash .ci/install-deps installs slurm-wlm and munge)"
done

D=$(mktemp -d "${TMPDIR:-/tmp}/rfslurm.XXXXXX")
teardown() {
  if [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ]; then scancel --quiet --user=root 2>/dev/null; fi
  for pidfile in "$D/slurmd.pid" "$D/slurmctld.pid" "$D/munge/munged.pid"; do
    [ -f "$pidfile" ] || continue
    pid=$(cat "$pidfile")
    kill "$pid" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
  done
  rm -rf "$D"
}
trap teardown EXIT
trap "exit 143" TERM INT

# --- the cluster -------------------------------------------------------------------------------
mkdir -p "$D/state" "$D/spool" "$D/munge"
mungekey --create --keyfile "$D/munge/munge.key" --force >/dev/null 2>&1 || skip "mungekey cannot make a key"
chmod 600 "$D/munge/munge.key"
munged --force --key-file "$D/munge/munge.key" --socket "$D/munge/munge.sock" \
  --pid-file "$D/munge/munged.pid" --log-file "$D/munge/munged.log" --seed-file "$D/munge/munge.seed" \
  || skip "munged does not start: $(tail -3 "$D/munge/munged.log" 2>/dev/null)"
host=$(hostname)
port=$((20000 + $$ % 20000))
cat >"$D/slurm.conf" <<EOF
ClusterName=rangeflowtest
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$D/munge/munge.sock
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1,bf_interval=1
DependencyParameters=kill_invalid_depend
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmdSpoolDir=$D/spool
StateSaveLocation=$D/state
SlurmctldLogFile=$D/slurmctld.log
SlurmdLogFile=$D/slurmd.log
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MinJobAge=600
KillWait=5
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 RealMemory=4096 State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$D/slurm.conf
slurmctld -f "$SLURM_CONF" || skip "slurmctld does not start: $(tail -3 "$D/slurmctld.log" 2>/dev/null)"
slurmd -f "$SLURM_CONF" || skip "slurmd does not start: $(tail -3 "$D/slurmd.log" 2>/dev/null)"
for _ in $(seq 100); do
  [ "$(sinfo -h -o %T 2>/dev/null)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -o %T 2>/dev/null)" = idle ] ||
  skip "the node does not come up idle ($(sinfo -h -o %T 2>&1)): $(tail -3 "$D/slurmctld.log") $(tail -3 "$D/slurmd.log")"
echo "cluster up in $D (ports $port, $((port + 1)))"

# --- the scans and a local run ---------------------------------------------------------------
scanners=("-20,-12,1.7" "20,12,1.7" "0,-15,1.7" "-10,14,1.7" "15,-14,1.7" "22,0,1.7")
mkdir -p "$D/scans"
for k in 0 1 2 3 4 5; do
  "$RF" synth --width 2400 --height 426 --scanner "${scanners[$k]}" --seed $((k + 1)) --threads 2 \
    --out "$D/scans/s$k.pfm" >/dev/null || fail "synth"
done
graph=("$SRC/graphs/parthenon.yaml" --var "scans=$D/scans/s*.pfm" --var min_triangles=0
       --var voxel_size=2.1 --var nx=18 --var ny=10 --var nz=6)
"$RF" run "${graph[@]}" --var "out=$D/local" --work "$D/local_work" --threads 2 -q >/dev/null || fail "local run"

submit() {  # WORK OUT: prints sbatch's job ids as submit prints them
  "$RF" submit "${graph[@]}" --var "out=$2" --work "$1" --slurm --scans-per-task 2 --voxel-tasks 4 \
    --threads 1 --memory 512MiB --sbatch --time=10
}
wait_queue_empty() {
  for _ in $(seq 900); do
    [ -z "$(squeue -h -o %i 2>/dev/null)" ] && return 0
    sleep 0.2
  done
  squeue; fail "jobs still queued after 180 s"
}
same_bytes() {  # OUT
  diff -r "$D/local" "$1" >/dev/null || fail "outputs of the split run in $1 differ from the local run"
  [ -s "$1/merged.ply" ] || fail "no merged.ply in $1"
}

# --- 3 + 4 + 1 tasks ---------------------------------------------------------------------------
start=$(date +%s)
out=$(submit "$D/w1" "$D/out1") || fail "submit: $out"
echo "$out"
echo "$out" | grep -q '^scans: job [0-9]*, 3 of 3 tasks' || fail "scans array not 3 tasks"
echo "$out" | grep -q '^voxels: job [0-9]*, 4 of 4 tasks (1,2,3,4), after job' || fail "voxels array not 4 tasks after scans"
echo "$out" | grep -q '^final: job [0-9]*, 1 task, after job' || fail "final job not after voxels"
wait_queue_empty
same_bytes "$D/out1"
for seg in scans-1-of-3 scans-2-of-3 scans-3-of-3 voxels-1-of-4 voxels-2-of-4 voxels-3-of-4 voxels-4-of-4 final; do
  [ -s "$D/w1/journal.d/$seg" ] || fail "no journal segment $seg"
done
echo "3 + 4 + 1 tasks: same bytes as the local run ($(($(date +%s) - start)) s)"

# --- a voxels task cancelled mid-run, then submit again -----------------------------------------
voxels2() {  # what status says of voxels:2/4: "DONE TOTAL"
  "$RF" status "${graph[@]}" --var "out=$D/out2" --work "$D/w2" |
    sed -n 's|^  voxels:2/4  \([0-9]*\)/\([0-9]*\) voxels done.*|\1 \2|p'
}
out=$(submit "$D/w2" "$D/out2") || fail "submit: $out"
echo "$out"
voxels_job=$(echo "$out" | sed -n 's/^voxels: job \([0-9]*\),.*/\1/p')
segment="$D/w2/journal.d/voxels-2-of-4"
# A record is appended whole, once its voxel's checkpoint is durable: a segment that is not empty
# holds a journaled voxel.
for _ in $(seq 6000); do [ -s "$segment" ] && break; sleep 0.02; done
[ -s "$segment" ] || fail "voxels task 2 journaled nothing in 120 s"
scancel "${voxels_job}_2" || fail "scancel"
wait_queue_empty
[ ! -e "$D/out2/merged.ply" ] || fail "final ran although a voxels task was cancelled"
"$RF" status "${graph[@]}" --var "out=$D/out2" --work "$D/w2" | grep -q '^  voxels:2/4 .*pending' ||
  fail "status does not show voxels:2/4 pending"
read -r done_before total < <(voxels2)
[ "${done_before:-0}" -ge 1 ] || fail "status shows no voxel of voxels:2/4 done after the cancel"
[ "$done_before" -lt "$total" ] ||
  fail "voxels task 2 finished all its $total voxels before scancel reached it: give it more voxels"
unit_names() { grep -ao '"unit":"[^"]*"' "$1" | sort; }
unit_names "$segment" >"$D/journaled-before"
declare -A before
for seg in scans-1-of-3 scans-2-of-3 scans-3-of-3 voxels-1-of-4 voxels-3-of-4 voxels-4-of-4; do
  before[$seg]=$(cat "$D/w2/parts/$seg/metrics.json" | md5sum)
done
out=$(submit "$D/w2" "$D/out2") || fail "submit again: $out"
echo "$out"
echo "$out" | grep -q '^scans:' && fail "submit again resubmitted scans parts"
echo "$out" | grep -q '^voxels: job [0-9]*, 1 of 4 tasks (2)$' || fail "submit again did not submit voxels task 2 alone"
echo "$out" | grep -q '^final: job [0-9]*, 1 task, after job' || fail "submit again did not submit final"
wait_queue_empty
same_bytes "$D/out2"
for seg in "${!before[@]}"; do
  [ "$(cat "$D/w2/parts/$seg/metrics.json" | md5sum)" = "${before[$seg]}" ] || fail "part $seg ran again"
done
# Inside the cancelled task: the voxels journaled before the cancel were not merged again, the
# others were, each once.
read -r done_after total_after < <(voxels2)
[ "$done_after" = "$total" ] && [ "$total_after" = "$total" ] ||
  fail "voxels:2/4 has $done_after/$total_after voxels done after the resubmission, expected $total/$total"
unit_names "$segment" >"$D/journaled-after"
[ -z "$(uniq -d "$D/journaled-after")" ] || fail "a voxel of voxels:2/4 is journaled twice"
grep -o '"name":"[^"]*","jobs":[0-9]*,"chunks_in":[1-9]' "$D/w2/parts/voxels-2-of-4/timeline.json" |
  sed 's/^"name":\("[^"]*"\).*/"unit":\1/' | sort >"$D/merged-again"
[ -z "$(comm -12 "$D/journaled-before" "$D/merged-again")" ] ||
  fail "voxels merged again although journaled before the cancel: $(comm -12 "$D/journaled-before" "$D/merged-again" | head -3)"
[ "$(sort -m "$D/journaled-before" "$D/merged-again")" = "$(cat "$D/journaled-after")" ] ||
  fail "the resubmitted voxels:2/4 merged $(wc -l <"$D/merged-again") voxels; $((total - done_before)) were left"
echo "voxels:2/4 cancelled with $done_before of $total voxels journaled; resubmitted, it merged the other $(wc -l <"$D/merged-again")"
out=$(submit "$D/w2" "$D/out2") || fail "submit a third time: $out"
echo "$out" | grep -q 'nothing to submit' || fail "a third submit found work: $out"
echo "cancelled voxels task: only voxels:2/4 and final resubmitted, same bytes ($(($(date +%s) - start)) s)"
echo PASSED
