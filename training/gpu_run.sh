#!/usr/bin/env bash
# The termination classifier on a GPU machine in one command: regenerate the data set on all cores,
# train EfficientNet-B1 on CUDA in the time left, evaluate on the held-out KTH buildings.
# With PUBLISHED=DIR (a published collection, e.g. a carried copy of ../shared/maps/published_kth_mit) it
# runs the recipe of stages 9c-17 instead: DIR's maps beside the generated set (GENERATE=generate_sim9c),
# the held-out KTH snapshots generated on their own, training, `training.refit` on the published val maps
# and `training.acceptance` (REAL=DIR adds the real runs) in $OUT/acceptance. Give that evaluation its time in
# EVAL_S: on 2 CPU cores, refit and acceptance of a 64 px model took about 3 minutes.
# In that mode GENERATE may name several generate configs, each set generated and combined beside the published
# maps, and MISSING_MAPS=1 writes each set's missing maps (what the saliency terms of stages 25-27 train on); a
# set's source is its config's name less "generate_", with "m" appended under MISSING_MAPS (sim9m, simcleanm),
# as in the model card's source_weights. FROM=CHECKPOINT starts training from that checkpoint's weights with its
# head (`training.weights`: its operating point taken out), e.g. the shipped explorekit/data/termination_b1.pt.
# Stage 24s's data over the whole set at the paper's 500 px, the step the model card leaves to a GPU:
#
#   PUBLISHED=training_runs/published_kth_mit REAL=training_runs/real_sequences MISSING_MAPS=1 \
#   GENERATE="generate_sim9c generate_simclean" FROM=explorekit/data/termination_b1.pt INPUT_SIZE=500 BATCH=32 LR=2.0e-5 EVAL_S=180 \
#   bash training/gpu_run.sh run output_stride=32 encoding=frontier downscale=levels margin_fraction=0.1 balance=episode \
#     late_weight=3.0 'source_weights={published:0.72,sim9m:0.14,simcleanm:0.14}' saliency_weight=0.5 \
#     saliency_shape_weight=3.0 'select_sources=[published]' zoom_probability=0.3 'zoom_range=[0.6,1.0]' \
#     artefact_probability=0.5 max_val_false_explored=0.03 missing_heat_max_fraction=0.05 patience=3
#
# with copies of ../shared/maps/published_kth_mit and ../shared/maps/real_sequences under training_runs/ carried
# beside .gpu_site (26 MB and 1 MB). EVAL_S=180 keeps three minutes for refit and acceptance, which read about
# 4 000 images at 500 px on the machine's CPU cores (one 500 px forward pass took 120 ms on 2 cores).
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
    local packages
    packages=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    rm -rf "$site" && mkdir -p "$site/explorekit-0.1.0.dist-info"
    for name in hydra omegaconf antlr4; do cp -r "$packages/$name" "$site/"; done
    for info in "$packages"/{hydra_core,omegaconf,antlr4_python3_runtime}-*.dist-info; do cp -r "$info" "$site/"; done
    cp "$packages"/explorekit-*.dist-info/{METADATA,entry_points.txt} "$site/explorekit-0.1.0.dist-info/"
    find "$site" -name __pycache__ -prune -exec rm -rf {} +
    du -sh "$site"
}

# The data set of stages 9c-27 at $1: the published maps and each GENERATE set combined (their sources named
# published and as above), and the held-out KTH snapshots (the test split alone, no SLAM error) beside them.
generate_mixed() {
    local parts="$1-parts" generator sim sets=()
    "$python" -m training.published "$PUBLISHED" "$parts/published" | tail -n 2
    for generator in ${GENERATE:-generate_sim9c}; do
        sim=${generator#generate_}${MISSING_MAPS:+m}
        "$python" -m training.generate --config-name="$generator" dataset_dir="$parts/$sim" n_jobs="$cores" progress=false \
            ${MISSING_MAPS:+missing_maps=true} 2>&1 | tail -n 5
        sets+=("$parts/$sim")
    done
    "$python" -m training.generate --config-name="${HELDOUT:-generate}" dataset_dir="$parts/heldout" n_jobs="$cores" progress=false \
        '~splits.train' '~splits.val' 'realism.slam_sigma_xy_m=[0.0,0.0]' 'realism.slam_sigma_theta_deg=[0.0,0.0]' 2>&1 | tail -n 3
    "$python" -m training.combine "$1" "$parts/published" "${sets[@]}"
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
        [ "$(wc -w <<< "${GENERATE:-generate}")" -eq 1 ] || { echo "GENERATE names several configs; that needs PUBLISHED=DIR" >&2; exit 2; }
        "$python" -m training.generate --config-name="${GENERATE:-generate}" dataset_dir="$data" n_jobs="$cores" progress=false 2>&1 | tail -n 5
    fi
    local from=()
    if [ -n "${FROM:-}" ]; then
        "$python" -m training.weights "$FROM" --out "$data-run/from_weights.pt"
        from=("pretrained=$data-run/from_weights.pt" pretrained_head=true)
    fi
    left_s=$(( ${BUDGET_S:-540} - ($(date +%s) - start) - ${EVAL_S:-60} ))
    echo "generation took $(( $(date +%s) - start )) s; training budget ${left_s} s"
    [ "$left_s" -gt 60 ] || { echo "too little time left to train" >&2; exit 3; }
    "$python" -m training.train dataset_dir="$data" output_dir="$data-run" \
        checkpoint_out="$out/termination_b1.pt" device="${DEVICE:-cuda}" input_size="${INPUT_SIZE:-256}" batch_size="${BATCH:-64}" \
        lr="${LR:-3.0e-4}" epochs=200 patience=8 max_minutes="$("$python" -c "print($left_s / 60)")" threads="$cores" \
        load_workers="$cores" save_every_steps=1000000 progress=false mlflow.enabled=false "${from[@]}" "$@" 2>&1 | tee "$out/train.log"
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
