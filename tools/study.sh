#!/usr/bin/env bash
# The human-demonstration study (issue: the authors' clip with the paper's protocol): each cell is one
# tools/reproduce.sh pipeline (hard -> soft -> deterministic + 1000-world noisy evaluation), all cells side
# by side on one GPU, each in its own results folder. Re-running the same command continues every cell
# (reproduce.sh resumes and skips what is done), so it fits time-limited jobs with DEADLINE.
#
#   CLIP=clip_bal.npz bash tools/study.sh                         # every cell, seed 1
#   CELLS="paper ssc" SEEDS="1 2" DEADLINE=540 bash tools/study.sh  # two cells, two seeds, stop after 540 s
#
# CLIP: the clip as converted (python tools/convert_motion.py <clip.csv> clip_bal.npz --height balanced).
# Cells (hard-stage settings; the soft stage and the evaluations always start from the first frames):
#   default  the project's default motion, the paper's protocol (re-ships policies/g1_*_default)
#   ablation the default motion, tracking reward only (STAGES=ablation)
#   paper    the clip, start frame from its first 6 frames (the paper)
#   rsi      the clip, start frame drawn over the whole clip (reference-state initialisation)
#   ssc      the clip, start-state curriculum: the whole clip at first, the first 6 frames from 70 % of training
# RESULTS_ROOT (logs/study), TRAIN_ARGS / PLAY_ARGS / STAT_WORLDS pass through to reproduce.sh.
set -uo pipefail
cd "$(dirname "$0")/.."
CELLS=${CELLS:-default ablation paper rsi ssc}
SEEDS=${SEEDS:-1}
ROOT=${RESULTS_ROOT:-logs/study}
CLIP=${CLIP:-clip_bal.npz}
mkdir -p "$ROOT"
cell() {  # cell <name> -> "<motion> <stages> <hard args>"
  case $1 in
    default)  echo "default complete" ;;
    ablation) echo "default ablation" ;;
    paper)    echo "$CLIP complete" ;;
    rsi)      echo "$CLIP complete env.events.start_frame.params.start_frames=-1" ;;
    ssc)      echo "$CLIP complete +env.curriculum.start_state={func:anneal_start_frames,params:{until:0.7}}" ;;
    *) echo "[study] unknown cell '$1' (known: default ablation paper rsi ssc)" >&2; return 2 ;;
  esac
}
pids=()
for c in $CELLS; do
  spec=$(cell "$c") || exit 2
  read -r motion stages hard <<< "$spec"
  if [ "$motion" != default ] && [ ! -f "$motion" ]; then echo "[study] $c: CLIP=$motion not found" >&2; exit 2; fi
  for s in $SEEDS; do
    out="$ROOT/${c}_seed$s"
    mkdir -p "$out"
    ( STAGES="$stages" RESULTS="$out" HARD_ARGS="$hard" TRAIN_ARGS="seed=$s logger=jsonl ${TRAIN_ARGS:-}" \
        PLAY_ARGS="video=false snapshots=0 plots=false ${PLAY_ARGS:-}" bash tools/reproduce.sh "$motion" >> "$out/study.log" 2>&1
      echo "[study] $c seed $s: rc=$?" >> "$out/study.log" ) &
    pids+=($!)
    sleep "${STAGGER:-20}"  # the first pipeline compiles the Warp kernels into the shared cache
  done
done
rc=0
for p in "${pids[@]}"; do wait "$p" || rc=1; done
for f in "$ROOT"/*/study.log; do tail -1 "$f"; done
exit $rc
