#!/bin/sh
# Run a command in a private network namespace whose loopback carries LCM's UDP multicast.
# Nothing on the host changes (no root needed where unprivileged user namespaces are allowed).
# Usage: scripts/in_netns.sh COMMAND [ARGS...]
exec unshare -rn sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' in_netns "$@"
