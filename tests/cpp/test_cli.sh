#!/bin/sh
# Command-line contract of aerloc_node and aerloc_grid_query that needs no network:
# exit 0 for --help, 2 for bad usage, 1 for a missing or corrupt grid.
# usage: test_cli.sh AERLOC_NODE AERLOC_GRID_QUERY TMPDIR
node=$1 query=$2 tmp=$3
fail=0
expect() {  # expect RC DESCRIPTION CMD...
  want=$1; what=$2; shift 2
  "$@" >"$tmp/cli_out.txt" 2>"$tmp/cli_err.txt"; got=$?
  if [ "$got" -ne "$want" ]; then
    echo "FAIL: $what: exit $got, expected $want"; cat "$tmp/cli_err.txt"; fail=1
  else
    echo "ok: $what (exit $got)"
  fi
}
expect 0 "node --help" "$node" --help
grep -q -- "--max-images" "$tmp/cli_out.txt" || { echo "FAIL: --help does not document --max-images"; fail=1; }
expect 2 "node unknown option" "$node" --grid x --bogus
expect 2 "node missing value" "$node" --grid
expect 2 "node bad number" "$node" --grid x --particles 12a
expect 2 "node negative max-images" "$node" --grid x --max-images -1
expect 2 "node without --grid" "$node"
expect 2 "node unknown measurement" "$node" --grid x --measurement sonar
expect 2 "node unknown odometry" "$node" --grid x --odometry gps
expect 2 "node brief without terrain map" "$node" --grid x --measurement brief
grep -q -- "--terrain-map" "$tmp/cli_err.txt" || { echo "FAIL: error does not name --terrain-map"; fail=1; }
expect 2 "node terrain map with the embedding" "$node" --grid x --terrain-map y.tmap
expect 1 "node missing grid" "$node" --grid "$tmp/no_such_grid.bin"
grep -q "no_such_grid.bin" "$tmp/cli_err.txt" || { echo "FAIL: error does not name the grid"; fail=1; }
[ "$(wc -l <"$tmp/cli_err.txt")" -eq 1 ] || { echo "FAIL: error is not one line"; fail=1; }
head -c 700 /dev/zero >"$tmp/zero_grid.bin"
expect 1 "node corrupt grid" "$node" --grid "$tmp/zero_grid.bin"
grep -q "magic" "$tmp/cli_err.txt" || { echo "FAIL: corrupt grid error does not say magic"; fail=1; }
expect 1 "node grid is a directory" "$node" --grid "$tmp"
grep -q "not a regular file" "$tmp/cli_err.txt" || { echo "FAIL: directory grid error does not say so"; fail=1; }
# Offline files are judged before anything is loaded (no grid needed to be refused).
printf 'not a log' >"$tmp/cli_in.lcmlog"
expect 1 "node --log-out equal to --log-in" "$node" --grid "$tmp/no_such_grid.bin" --log-in "$tmp/cli_in.lcmlog" --log-out "$tmp/cli_in.lcmlog"
grep -q "is the same file as --log-in" "$tmp/cli_err.txt" || { echo "FAIL: same-file error does not say so"; fail=1; }
[ "$(cat "$tmp/cli_in.lcmlog")" = "not a log" ] || { echo "FAIL: --log-in was changed"; fail=1; }
expect 1 "node --log-out a device" "$node" --grid "$tmp/no_such_grid.bin" --log-in "$tmp/cli_in.lcmlog" --log-out /dev/null
grep -q "exists and is a device" "$tmp/cli_err.txt" || { echo "FAIL: device error does not say so"; fail=1; }
# One event (sync word, event 0, time 0, channel length 1, data length 2^31-1), then 1 byte.
printf '\355\241\332\001\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\001\177\377\377\377Cx' >"$tmp/cli_lying.lcmlog"
expect 1 "node lying log" "$node" --grid "$tmp/no_such_grid.bin" --log-in "$tmp/cli_lying.lcmlog" --log-out "$tmp/cli_out.lcmlog"
grep -q "run past the end of the file" "$tmp/cli_err.txt" || { echo "FAIL: lying log error does not say so"; fail=1; }
expect 1 "grid_query missing grid" "$query" "$tmp/no_such_grid.bin" 0 0 0
expect 1 "grid_query usage" "$query" "$tmp/no_such_grid.bin" 0 0
exit $fail
