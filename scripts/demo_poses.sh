#!/bin/bash
# Usage: scripts/demo_poses.sh REPO OUTDIR
# The demo flight offline through aerloc_node under each measurement kind, its poses dumped as
# text (OUTDIR/demo_KIND.poses.txt): run it on two commits and `cmp` the dumps to show that a
# restructuring changed no number (issue 16 item 6). AERLOC_BUILD selects the build (default build).
set -euo pipefail
repo=$1; out=$2; mkdir -p $out
cd $repo
export PYTHONPATH=$repo/python
py=$repo/.venv/bin/python
build=${AERLOC_BUILD:-build}
# 1. demo flight offline (same seeds → same poses), for the four measurement kinds
$py -m train.simulate --area demo --steps 200 --seed 0 --truth $out/truth.csv --log-out $out/demo_in.lcmlog
for m in embedding brief terrain-counts object-counts; do
  extra=""
  [ $m != embedding ] && extra="--measurement $m --terrain-map demo/terrain.tmap --terrain-model models/terrain.onnx --detector-model models/detector.onnx"
  $build/aerloc_node --grid demo/grid.bin --model models/image.onnx --seed 0 --log-in $out/demo_in.lcmlog --log-out $out/demo_$m.lcmlog $extra 2> $out/demo_$m.stderr
done
$py - "$out" "$repo/$build/lcm_gen/python" <<'PY'
import sys, lcm
sys.path.insert(0, sys.argv[2])
import aerloc
out = sys.argv[1]
for m in ["embedding", "brief", "terrain-counts", "object-counts"]:
    with open(f"{out}/demo_{m}.poses.txt", "w") as f:
        for e in lcm.EventLog(f"{out}/demo_{m}.lcmlog", "r"):
            if e.channel == "AERLOC_POSE":
                p = aerloc.pose_t.decode(e.data)
                f.write(f"{p.utime} {p.x!r} {p.y!r} {p.yaw!r} {p.latitude!r} {p.longitude!r} {list(map(list, p.covariance))!r} {p.effective_particles!r} {p.particles} {p.converged} {p.cluster_weight!r}\n")
PY
