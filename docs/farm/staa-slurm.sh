#!/usr/bin/env bash
# Slurm: render a frame range with staa as a job array of (frame, band) tasks,
# then merge each frame's bands in a second array that starts when every render
# task has succeeded (--dependency=afterok). See docs/FARM.md.
#
# Submit (on a login node, with staa on PATH or STAA_BIN set):
#   STAA_SCENE=$PWD/scenes/checker_fall.toml STAA_OUT=$PWD/renders \
#   STAA_FIRST=1 STAA_LAST=100 STAA_TILES=4 STAA_WIDTH=1920 STAA_HEIGHT=1080 \
#       docs/farm/staa-slurm.sh submit
#
# Optional: STAA_STEP (every STEP-th frame, default 1), STAA_NAME (file stem,
# default "frame"), STAA_BIN (default "staa"). Frames go to
# $STAA_OUT/$STAA_NAME.####.exr, bands to $STAA_OUT/tiles/.
#
# Slurm runs this same file as `staa-slurm.sh render` / `staa-slurm.sh merge` with
# SLURM_ARRAY_TASK_ID set: render task i is frame FIRST + (i / TILES) * STEP,
# band i % TILES + 1; merge task j is frame FIRST + j * STEP. A task that is
# cancelled or times out gets SIGTERM: staa stops, writes nothing, exits 1, and the
# task can be requeued; --skip-existing makes a requeued task skip finished work.
#SBATCH --cpus-per-task=4
#SBATCH --output=staa-%A_%a.log
set -euo pipefail

: "${STAA_SCENE:?set STAA_SCENE to the scene file}"
: "${STAA_OUT:?set STAA_OUT to the output directory}"
: "${STAA_FIRST:?set STAA_FIRST}" "${STAA_LAST:?set STAA_LAST}"
: "${STAA_TILES:?set STAA_TILES}" "${STAA_WIDTH:?set STAA_WIDTH}" "${STAA_HEIGHT:?set STAA_HEIGHT}"
STAA_STEP=${STAA_STEP:-1}
STAA_NAME=${STAA_NAME:-frame}
STAA_BIN=${STAA_BIN:-staa}
frames=$(( (STAA_LAST - STAA_FIRST) / STAA_STEP + 1 ))
threads=()
if [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then threads=(--threads "$SLURM_CPUS_PER_TASK"); fi

band() { # the crop window of band $1 (1-based) of STAA_TILES
    local y0=$(( ($1 - 1) * STAA_HEIGHT / STAA_TILES )) y1=$(( $1 * STAA_HEIGHT / STAA_TILES ))
    echo "0,$y0,$STAA_WIDTH,$y1"
}

case "${1:-}" in
submit)
    self=$(realpath "$0")
    render=$(sbatch --parsable --export=ALL --job-name=staa-render \
        --array="0-$(( frames * STAA_TILES - 1 ))" "$self" render)
    merge=$(sbatch --parsable --export=ALL --job-name=staa-merge \
        --dependency="afterok:${render%%;*}" --array="0-$(( frames - 1 ))" "$self" merge)
    echo "render array ${render%%;*}, merge array ${merge%%;*}"
    ;;
render)
    i=${SLURM_ARRAY_TASK_ID:?not in a Slurm array task}
    frame=$(( STAA_FIRST + (i / STAA_TILES) * STAA_STEP ))
    tile=$(( i % STAA_TILES + 1 ))
    mkdir -p "$STAA_OUT/tiles"
    exec "$STAA_BIN" render "$STAA_SCENE" --res "${STAA_WIDTH}x${STAA_HEIGHT}" "${threads[@]}" \
        --frames "$frame" --crop "$(band "$tile")" --skip-existing \
        -o "$STAA_OUT/tiles/$STAA_NAME.####.tile$tile-of-$STAA_TILES.exr"
    ;;
merge)
    j=${SLURM_ARRAY_TASK_ID:?not in a Slurm array task}
    f=$(printf %04d $(( STAA_FIRST + j * STAA_STEP )))
    parts=()
    for ((t = 1; t <= STAA_TILES; t++)); do
        parts+=("$STAA_OUT/tiles/$STAA_NAME.$f.tile$t-of-$STAA_TILES.exr")
    done
    exec "$STAA_BIN" merge "${parts[@]}" -o "$STAA_OUT/$STAA_NAME.$f.exr"
    ;;
*)
    echo "usage: $0 submit | render | merge (see the comments at the top)" >&2
    exit 2
    ;;
esac
