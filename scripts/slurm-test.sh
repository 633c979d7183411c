#!/usr/bin/env bash
# The scale-out recipe on Slurm (issue 15): a one-node cluster (tools/slurm/one-node-cluster.sh)
# in a private network namespace that this script creates, and crates/ibo-cli/tests/slurm.rs
# against it. Installs Debian's slurmctld, slurmd, slurm-client and munge when missing. Needs
# root (apt-get, unshare, runuser). scripts/test.sh calls it.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v srun >/dev/null || ! command -v munged >/dev/null; then
    echo "== installing slurmctld slurmd slurm-client munge (Debian packages)"
    apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        slurmctld slurmd slurm-client munge >/dev/null
fi
cargo test -p ibo-cli --locked --test slurm --no-run
dir=$(mktemp -d /tmp/ibo-slurm-cluster.XXXXXX)
# A namespace of its own: the daemons, srun and the test see only this loopback.
unshare --net bash -c '
    set -euo pipefail
    ip link set lo up
    ip addr add 10.254.0.1/32 dev lo
    tools/slurm/one-node-cluster.sh start "$0" 4
    trap "tools/slurm/one-node-cluster.sh stop \"$0\"" EXIT
    SLURM_CONF="$0/slurm.conf" cargo test -p ibo-cli --locked --test slurm -- --ignored
' "$dir"
rm -rf "$dir"
