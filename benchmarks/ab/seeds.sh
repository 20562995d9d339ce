#!/usr/bin/env bash
# Train configurations side by side on the same seeds and the same f, evaluate each on the test tasks and keep its
# records: the A/B protocol of docs/RESULTS.md in one command.
#
#   bash benchmarks/ab/seeds.sh "12 13" eps40=benchmarks/ab/default_eps1e-8.yml tdeps40=benchmarks/ab/td_a3c_bc_eps1e-8.yml
#
# For each seed S, f is pretrained once into runs/fS/encoder.pt (the default's: 160 houses, 16 epochs, distance and
# bearing; kept when the file exists; a config that pretrains another f is refused by --encoder's check; TRAIN_HOUSES=N
# pretrains it on N training houses a category instead of 40, into runs/fS_hN, for configs with env_kwargs
# train_houses: N) and every
# NAME=CONFIG trains on it into runs/NAME_sS: a new run, continued with --resume when the directory holds an
# unfinished one, left alone when finished. Each finished run's best_model.zip is evaluated on the test tasks with
# known and novel targets, and its config.yml, evaluations.json, train_summary.json, encoder.pt.json and the two
# metrics.json (as test_{known,novel}_metrics.json) are copied to docs/results/runs/NAME_sS (a finished run with its
# records is left alone). The processes of a stage run at once, one torch thread each (on 2 cores two at once take
# about 65 min for 250k steps, four about twice that). Logs: runs/fS/pretrain.log, runs/NAME_sS.log.
# DRY=1 prints the commands instead of running them.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ $# -lt 2 ]; then
    echo "usage: bash benchmarks/ab/seeds.sh \"SEED ...\" NAME=CONFIG [NAME=CONFIG ...]" >&2
    exit 2
fi
seeds=$1
shift
for pair in "$@"; do
    name=${pair%%=*}
    config=${pair#*=}
    if [ "$name" = "$pair" ] || [ -z "$name" ] || [ ! -f "$config" ]; then
        echo "seeds.sh: $pair: expected NAME=CONFIG with CONFIG an existing YAML file" >&2
        exit 2
    fi
done
export OMP_NUM_THREADS=1
exec 3>&1  # the commands DRY=1 prints, past the logs' redirections
run() { if [ -n "${DRY:-}" ]; then echo "$*" >&3; else "$@"; fi; }
log() { if [ -n "${DRY:-}" ]; then echo /dev/null; else echo "$1"; fi; }

houses=${TRAIN_HOUSES:-40}
fdir() { if [ "$houses" = 40 ]; then echo "runs/f$1"; else echo "runs/f$1_h$houses"; fi; }

pretrain() {
    local s=$1 f
    f=$(fdir "$s")
    [ -f "$f/encoder.pt" ] && [ -f "$f/encoder.pt.json" ] && return 0
    run mkdir -p "$f"
    run sb3-infonav pretrain --out "$f/encoder.pt" --train-houses "$houses" --epochs 16 --seed "$s" \
        --geometry-coef 1.0 --state-dim 256 > "$(log "$f/pretrain.log")" 2>&1
}

finished() {  # a train_summary.json that is not an interrupted run's
    [ -f "$1/train_summary.json" ] && python -c "import json, sys; sys.exit(json.load(open('$1/train_summary.json')).get('interrupted', False))"
}

train_and_record() {
    local name=$1 config=$2 s=$3
    local out="runs/${name}_s$s" rec="docs/results/runs/${name}_s$s"
    if finished "$out"; then
        if [ -f "$rec/test_novel_metrics.json" ]; then
            echo "$out: finished and recorded in $rec"
            return 0
        fi
    elif [ -f "$out/config.yml" ]; then
        run sb3-infonav train --resume "$out" >> "$(log "$out.log")" 2>&1
    else
        run sb3-infonav train --config "$config" --out "$out" --seed "$s" --encoder "$(fdir "$s")/encoder.pt" \
            > "$(log "$out.log")" 2>&1
    fi
    if [ -z "${DRY:-}" ] && ! finished "$out"; then  # stopped by a signal: its best model is not the run's
        echo "$out: interrupted, not recorded; run the same command again to continue it" >&2
        return 1
    fi
    for t in known novel; do
        run sb3-infonav evaluate "$out/best_model.zip" --split test --targets $t --out "runs/eval/${name}_s$s/test_$t" \
            >> "$(log "$out.log")" 2>&1
    done
    run mkdir -p "$rec"
    run cp "$out/config.yml" "$out/evaluations.json" "$out/train_summary.json" "$out/encoder.pt.json" "$rec/"
    for t in known novel; do run cp "runs/eval/${name}_s$s/test_$t/metrics.json" "$rec/test_${t}_metrics.json"; done
    echo "$out: recorded in $rec"
}

pids=()
for s in $seeds; do pretrain "$s" & pids+=($!); done
for p in "${pids[@]}"; do wait "$p" || { echo "seeds.sh: pretraining failed; see runs/f*/pretrain.log" >&2; exit 1; }; done
pids=()
for s in $seeds; do
    for pair in "$@"; do train_and_record "${pair%%=*}" "${pair#*=}" "$s" & pids+=($!); done
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=1; done
exit $status
