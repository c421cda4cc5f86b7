#!/usr/bin/env bash
# Rebuild the committed SUMO networks from their node/edge files with the netconvert of the
# project's Python environment (.venv, created by any tacood command on first use).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
export SUMO_HOME="${SUMO_HOME:-$here/../.venv/lib/python3.11/site-packages/sumo}"
nc="${NETCONVERT:-$here/../.venv/lib/python3.11/site-packages/sumo/bin/netconvert}"
for name in intersection t-junction roundabout; do
  extra=()
  [ "$name" = roundabout ] && extra=(--roundabouts.guess true)
  "$nc" --node-files "$here/$name/$name.nod.xml" --edge-files "$here/$name/$name.edg.xml" \
    --no-turnarounds true --offset.disable-normalization true --junctions.corner-detail 5 --sidewalks.guess true \
    "${extra[@]}" --output-file "$here/$name/$name.net.xml"
done
