#!/usr/bin/env bash
# The termination classifier on a GPU machine in one command: regenerate the data set on all cores,
# train EfficientNet-B1 on CUDA in the time left, evaluate on the held-out KTH buildings.
# With PUBLISHED=DIR (a published collection, e.g. a carried copy of ../shared/maps/published_kth_mit) it
# runs the recipe of stages 9c-17 instead: DIR's maps beside the generated set (GENERATE=generate_sim9c),
# the held-out KTH snapshots generated on their own, training, `training.refit` on the published val maps
# and `training.acceptance` (REAL=DIR adds the real runs) in $OUT/acceptance. Give that evaluation its time in
# EVAL_S: on 2 CPU cores, refit and acceptance of a 64 px model took about 3 minutes.
#
#   bash training/gpu_run.sh prepare   # here: .gpu_site/ with the pure-Python packages the GPU image lacks
#   bash training/gpu_run.sh run [key=value ...]   # there, with .gpu_site carried; results in $OUT (or training_runs/gpu)
#                                      # the key=value pairs are passed on to training.train (e.g. zoom_probability=0.3)
#
# The GPU image has torch, torchvision, numba, OpenCV, scikit-learn and joblib but not hydra-core,
# omegaconf or antlr4 (all pure Python), and no explorekit install: `prepare` copies those three from
# .venv and writes the explorekit distribution's entry points, which is how the plugins are found.
# `run` keeps to BUDGET_S seconds (default 540, inside the 10-minute limit of one device command):
# training gets what generation leaves, minus EVAL_S for the final evaluation. DEVICE=cpu and
# GENERATE=generate_tiny EVAL_SPLIT=val (its data set has no test split) give a smoke run of the same
# steps on a machine without a GPU. DATA is where the data set is generated (default training_runs/gpu_data,
# beside the results and outside $OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
site=.gpu_site

prepare() {
    local packages=.venv/lib/python3.11/site-packages
    rm -rf "$site" && mkdir -p "$site/explorekit-0.1.0.dist-info"
    for name in hydra omegaconf antlr4; do cp -r "$packages/$name" "$site/"; done
    for info in "$packages"/{hydra_core,omegaconf,antlr4_python3_runtime}-*.dist-info; do cp -r "$info" "$site/"; done
    cp "$packages"/explorekit-*.dist-info/{METADATA,entry_points.txt} "$site/explorekit-0.1.0.dist-info/"
    find "$site" -name __pycache__ -prune -exec rm -rf {} +
    du -sh "$site"
}

# The data set of stages 9c-17 at $1: the published maps and the GENERATE set combined (their sources named
# published and the GENERATE config's name less "generate_", e.g. sim9c), and the held-out KTH snapshots
# (the test split alone, no SLAM error) beside them.
generate_mixed() {
    local parts="$1-parts" generator=${GENERATE:-generate_sim9c}
    local sim=${generator#generate_}
    "$python" -m training.published "$PUBLISHED" "$parts/published" | tail -n 2
    "$python" -m training.generate --config-name="$generator" dataset_dir="$parts/$sim" n_jobs="$cores" progress=false 2>&1 | tail -n 5
    "$python" -m training.generate --config-name="${HELDOUT:-generate}" dataset_dir="$parts/heldout" n_jobs="$cores" progress=false \
        '~splits.train' '~splits.val' 'realism.slam_sigma_xy_m=[0.0,0.0]' 'realism.slam_sigma_theta_deg=[0.0,0.0]' 2>&1 | tail -n 3
    "$python" -m training.combine "$1" "$parts/published" "$parts/$sim"
}

run() {
    local start out cores left_s python=${PYTHON:-python3} data=${DATA:-training_runs/gpu_data}
    start=$(date +%s)
    out=${OUT:-training_runs/gpu}
    cores=$(nproc)
    [ -d "$site" ] || { echo "no $site: run 'bash training/gpu_run.sh prepare' here and carry $site" >&2; exit 2; }
    export PYTHONPATH="$PWD/$site:$PWD:$PWD/plugins" PYTHONUNBUFFERED=1
    mkdir -p "$out"
    { nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || echo "no GPU: $(nproc) CPU cores"; } | tee "$out/machine.txt"
    if [ -n "${PUBLISHED:-}" ]; then
        generate_mixed "$data"
    else
        "$python" -m training.generate --config-name="${GENERATE:-generate}" dataset_dir="$data" n_jobs="$cores" progress=false 2>&1 | tail -n 5
    fi
    left_s=$(( ${BUDGET_S:-540} - ($(date +%s) - start) - ${EVAL_S:-60} ))
    echo "generation took $(( $(date +%s) - start )) s; training budget ${left_s} s"
    [ "$left_s" -gt 60 ] || { echo "too little time left to train" >&2; exit 3; }
    "$python" -m training.train dataset_dir="$data" output_dir="$data-run" \
        checkpoint_out="$out/termination_b1.pt" device="${DEVICE:-cuda}" input_size="${INPUT_SIZE:-256}" batch_size="${BATCH:-64}" \
        lr="${LR:-3.0e-4}" epochs=200 patience=8 max_minutes="$("$python" -c "print($left_s / 60)")" threads="$cores" \
        load_workers="$cores" save_every_steps=1000000 progress=false mlflow.enabled=false "$@" 2>&1 | tee "$out/train.log"
    cp "$data-run/metrics.json" "$out/"
    if [ -n "${PUBLISHED:-}" ]; then
        "$python" -m training.refit "$out/termination_b1.pt" "$data" --max-val-false-explored 0.03 --sources published --out "$out/refit.pt"
        "$python" -m training.acceptance --checkpoint "$out/refit.pt" --published "$data-parts/published/manifest.csv" \
            --heldout "$data-parts/heldout/test" ${REAL:+--real "$REAL"} --out "$out/acceptance" > /dev/null
        cat "$out/acceptance/acceptance.json"
    else
        "$python" -m training.evaluate "$data/${EVAL_SPLIT:-test}" --checkpoint "$out/termination_b1.pt" --out "$out/heldout"
    fi
    echo "total $(( $(date +%s) - start )) s"
}

case "${1:-}" in
    prepare) prepare ;;
    run) shift; run "$@" ;;
    *) echo "usage: bash training/gpu_run.sh prepare | run [training.train overrides]" >&2; exit 2 ;;
esac
