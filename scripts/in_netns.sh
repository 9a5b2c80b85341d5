#!/bin/sh
# Run a command where LCM's UDP multicast works, without changing the host's network: in a
# private network namespace whose loopback carries a multicast route (unshare -rn needs no root
# where unprivileged user namespaces are allowed). Where they are not, fall back to the host's
# own multicast route if it has one.
# Usage: scripts/in_netns.sh COMMAND [ARGS...]
if unshare -rn true 2>/dev/null; then
  exec unshare -rn sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' in_netns "$@"
fi
if ip route get 239.255.76.67 >/dev/null 2>&1; then
  echo "in_netns: no user namespaces here; using the host's multicast route" >&2
  exec "$@"
fi
echo "in_netns: cannot create a network namespace (unshare -rn) and the host has no multicast route;" \
     "allow unprivileged user namespaces or run: sudo ip route add 224.0.0.0/4 dev lo" >&2
exit 1
