#!/usr/bin/env bash
# Runs a command in a fresh network namespace whose only interface is loopback, then
# deletes the namespace and every process left in it. Ray binds the machine's own
# non-loopback address even when told 127.0.0.1; inside this namespace it can only use
# 127.0.0.1, so a test or benchmark cluster never reaches another address. Needs root
# (CAP_SYS_ADMIN) and iproute2's `ip`.
#   scripts/loopback_netns.sh COMMAND [ARGS...]
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 COMMAND [ARGS...]" >&2; exit 2; }
ns="pfc-lo-$$"
cleanup() {
    for sig in TERM KILL; do
        pids=$(ip netns pids "$ns" 2>/dev/null || true)
        [ -z "$pids" ] && break
        kill -"$sig" $pids 2>/dev/null || true
        sleep 1
    done
    ip netns del "$ns" 2>/dev/null || true
}
ip netns add "$ns"
trap cleanup EXIT
trap 'exit 130' INT TERM
ip netns exec "$ns" ip link set lo up
set +e
ip netns exec "$ns" "$@"
rc=$?
exit $rc
