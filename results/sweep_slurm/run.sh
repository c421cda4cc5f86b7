#!/usr/bin/env bash
# A sweep as a Slurm job array on this one machine: munge, slurmctld and slurmd started with a
# scratch configuration, `scenarios/sweeps/slurm.sbatch` submitted as a 2-task array (shards 0/2
# and 1/2 of results/sweep_slurm/sweep.yaml), then `tacood sweep --collect`, then the daemons
# stopped. Run as root from the repository root after `cargo build` (Debian: apt-get install -y
# slurm-wlm munge). Writes results/sweep_slurm/{table.csv,table.md,summary.md,log.txt,slurm/}.
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/sweep_slurm
bin=${TACOOD_BIN:-target/debug/tacood}
scratch=$(mktemp -d /tmp/tacood-slurm.XXXXXX)
out=$scratch/sweep
log=$here/log.txt
node=$(hostname -s)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
mkdir -p "$scratch"/{state,spool,log} "$here/slurm"
: > "$log"
say() { echo "[$(date -u +%H:%M:%S)] $*" | tee -a "$log"; }

cat > "$scratch/slurm.conf" <<CONF
ClusterName=tacood
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/slurmctld.pid
SlurmdPidFile=$scratch/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
NodeName=$node CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$scratch/slurm.conf

stop() {
  for p in "$scratch/slurmd.pid" "$scratch/slurmctld.pid"; do
    [ -f "$p" ] && kill "$(cat "$p")" 2>/dev/null || true
  done
  if [ -n "${started_munge:-}" ] && [ -f /run/munge/munged.pid ]; then
    kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true
  fi
  cp "$scratch"/log/*.log "$here/slurm/" 2>/dev/null || true
}
trap stop EXIT

say "machine: $(nproc) CPUs, ${mem} MiB for Slurm, $(lsb_release -ds 2>/dev/null || grep PRETTY /etc/os-release | cut -d= -f2), $(slurmctld -V), $(munged -V 2>&1 | head -1)"
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  [ -s /etc/munge/munge.key ] || mungekey -c
  chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
  mkdir -p /run/munge && chown munge:munge /run/munge
  runuser -u munge -- /usr/sbin/munged
  started_munge=1
fi
munge -n | unmunge | grep -q 'STATUS: *Success' && say "munge: ok"
slurmctld
slurmd
for _ in $(seq 60); do
  sinfo -h -o '%t' 2>/dev/null | grep -q idle && break
  sleep 1
done
say "sinfo: $(sinfo -h -o '%P %D %t %c')"

say "tacood sweep $here/sweep.yaml --list:"
"$bin" sweep "$here/sweep.yaml" --list | tee -a "$log"
job=$(TACOOD_BIN=$bin sbatch --parsable --array=0-1 --cpus-per-task=1 \
  --output="$scratch/log/slurm-%A_%a.out" \
  scenarios/sweeps/slurm.sbatch "$here/sweep.yaml" "$out")
say "submitted job array $job (2 shards)"
while squeue -h -j "$job" 2>/dev/null | grep -q .; do sleep 5; done
sacct -j "$job" >/dev/null 2>&1 || true
say "job array $job finished; shard logs:"
for f in "$scratch"/log/slurm-*.out; do
  echo "--- $(basename "$f")" | tee -a "$log"
  tee -a "$log" < "$f"
done
"$bin" sweep "$here/sweep.yaml" --out "$out" --collect | tee -a "$log"
for f in table.csv table.md summary.md; do cp "$out/$f" "$here/$f"; done
for r in "$out"/runs/*/; do
  say "$(basename "$r"): $(cat "$r/result.json" | tr -d '\n ')"
done
say "done"
