#!/usr/bin/env bash
# docs/meshing.md's table from the release build: one process per scene and
# resolution (so that the peak memory is that run's), like scripts/mesh-figures.
#   ./figures.sh [RESOLUTIONS...]   (default 128 256 512 1024)
set -euo pipefail
cd "$(dirname "$0")"
bin=target/release/fidget-mesh-peer
resolutions=("${@:-128 256 512 1024}")
read -r -a resolutions <<<"${resolutions[*]}"
echo "load average: $(cat /proc/loadavg)"
echo "| scene | resolution | grid | triangles | bricks | meshing (s) | writing .glb (s) | peak memory (MiB) |"
echo "|---|---:|---|---:|---:|---:|---:|---:|"
for scene in csg showcase mesh blobs; do
  for n in "${resolutions[@]}"; do
    "$bin" figures "../../scenes/$scene.json" "$n"
  done
done
echo "load average: $(cat /proc/loadavg)"
