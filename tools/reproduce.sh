#!/usr/bin/env bash
# Reproduce the paper's experiments on one GPU: g1_hard -> g1_soft on a motion, the tracking-only
# ablation through the same two stages, deterministic and 1000-world noisy evaluation, Table II.
#
#   bash tools/reproduce.sh                       # default motion, results in logs/reproduce/default
#   bash tools/reproduce.sh /path/to/bones.csv    # a BONES-SEED clip (e.g. the paper's)
# Each training command resumes if re-run after an interruption (resume=<its folder>).
# TRAIN_ARGS / PLAY_ARGS / STAT_WORLDS tune it, e.g. a CPU smoke run:
#   TRAIN_ARGS="device=cpu agent.num_envs=2 agent.max_iterations=1" PLAY_ARGS="device=cpu video=false" STAT_WORLDS=2 bash tools/reproduce.sh
set -euo pipefail
cd "$(dirname "$0")/.."
MOTION=${1:-default}
NAME=$( [ "$MOTION" = default ] && echo default || basename "${MOTION%.*}" )
OUT=${OUT:-logs/reproduce/$NAME}
mkdir -p "$OUT"

train() {  # train <dir> <args...>: start, or resume if the folder already holds checkpoints
  local dir=$1; shift
  if ls "$dir"/model_*.pt >/dev/null 2>&1; then python tools/train.py resume="$dir" ${TRAIN_ARGS:-}
  else python tools/train.py checkpoint_dir="$dir" "$@" ${TRAIN_ARGS:-}; fi
}

time train "$OUT/g1_hard" task=g1_hard motion="$MOTION"
time train "$OUT/g1_soft" task=g1_soft motion="$MOTION" init_checkpoint="$OUT/g1_hard"
time train "$OUT/track_hard" task=ablation_track_only motion="$MOTION"
time train "$OUT/track_soft" task=ablation_track_only_soft motion="$MOTION" init_checkpoint="$OUT/track_hard"

P=${PLAY_ARGS:-}
python tools/play.py checkpoint="$OUT/g1_soft" floor=soft out="$OUT/play_g1_soft" label=complete_reward $P
python tools/play.py checkpoint="$OUT/track_soft" floor=soft out="$OUT/play_track_soft" label=tracking_only $P
python tools/play.py checkpoint="$OUT/g1_hard" floor=hard out="$OUT/play_g1_hard" label=g1_hard_on_hard $P
python tools/play.py checkpoint="$OUT/g1_soft" floor=soft num_envs=${STAT_WORLDS:-1000} noise=train video=false snapshots=0 \
  out="$OUT/stat_g1_soft" label=complete_reward_noisy $P
python tools/compare.py "$OUT/play_track_soft" "$OUT/play_g1_soft" "$OUT/stat_g1_soft" --paper | tee "$OUT/table.md"
