#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for testing the workflow's SLURM profile for real.
#
#   sudo bash scripts/slurm_local.sh          # install (apt), configure and start munge, slurmctld, slurmd
#   sudo bash scripts/slurm_local.sh stop     # stop the daemons this script started (by their pid files)
#   sudo bash scripts/slurm_local.sh status   # sinfo + the job completion log
#
# Debian bookworm (slurm-wlm 22.05), run as root, no systemd needed: the daemons are started
# directly. One node named after `hostname -s` with the CPUs and memory `slurmd -C` reports, one
# partition `local` (the default), memory as a consumable resource (a job asking for more than
# the node has is refused, so the rules' mem_mb declarations are checked), no cgroups.
#
# Accounting: no slurmdbd (it needs a MySQL/MariaDB server). Finished jobs are written by the job
# completion plugin to $JOBCOMP (jobcomp/filetxt), which `sacct -c` reads:
#   sacct -c --format=JobID,JobName%40,State,ExitCode,Elapsed,NCPUS
# Plain `sacct` answers "Slurm accounting storage is disabled", so the snakemake SLURM executor
# is told to poll job states with squeue instead (workflow/profiles/slurm: status-command squeue,
# kept honest by MinJobAge below, which keeps finished jobs visible to squeue for a day).
set -euo pipefail

JOBCOMP=/var/log/slurm/jobcomp.log
CONF=/etc/slurm/slurm.conf

log() { printf '%s slurm_local: %s\n' "$(date +%T)" "$*"; }

stop() {
    # slurmd, slurmctld, munged, in that order; only the processes named in our pid files
    local pidfile pid
    for pidfile in /run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid; do
        pid=$(cat "$pidfile" 2>/dev/null || true)
        if [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null; then
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
    done
}

case "${1:-start}" in
    stop) stop; exit 0 ;;
    status) sinfo; squeue; [[ -f $JOBCOMP ]] && tail -n 20 "$JOBCOMP"; exit 0 ;;
    start) ;;
    *) echo "usage: $0 [start|stop|status]" >&2; exit 64 ;;
esac

[[ $(id -u) -eq 0 ]] || { echo "slurm_local.sh must run as root (apt-get and the SLURM daemons)" >&2; exit 1; }

started=$(date +%s)
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    log "installing slurm-wlm and munge (apt)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi
log "packages ready after $(( $(date +%s) - started )) s"

stop  # a rerun reconfigures from scratch

# munge: the package creates the key; make one if it did not
install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
install -d -o munge -g munge -m 0755 /run/munge
[[ -s /etc/munge/munge.key ]] || { mungekey --create --force; chown munge:munge /etc/munge/munge.key; }
chmod 0400 /etc/munge/munge.key
runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid
munge -n | unmunge >/dev/null

host=$(hostname -s)
node=$(slurmd -C | head -n 1)  # NodeName=<host> CPUs=.. Boards=.. SocketsPerBoard=.. ... RealMemory=..
install -d -o slurm -g slurm /var/lib/slurm/slurmctld /var/log/slurm
install -d /var/lib/slurm/slurmd
install -d -m 0755 /etc/slurm
cat > "$CONF" <<EOF
# Written by nssm scripts/slurm_local.sh: a single-node test cluster on $host.
ClusterName=nssm-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
StateSaveLocation=/var/lib/slurm/slurmctld
SlurmdSpoolDir=/var/lib/slurm/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
AuthType=auth/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# finished jobs stay visible to squeue (the executor's status command) for a day
MinJobAge=86400
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=5
JobCompType=jobcomp/filetxt
JobCompLoc=$JOBCOMP
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
touch "$JOBCOMP" && chown slurm:slurm "$JOBCOMP"

slurmctld
slurmd
for _ in $(seq 60); do
    sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
    sleep 1
done
if ! sinfo -h -o '%t' | grep -qE '^(idle|mix|alloc)'; then
    sinfo -R || true
    tail -n 20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2
    echo "slurm_local.sh: the node did not come up (logs above)" >&2
    exit 1
fi
srun -N1 -n1 -t 1 true
log "up after $(( $(date +%s) - started )) s: $(sinfo -h -o '%P %D nodes, %c CPUs, %m MB, %t')"
