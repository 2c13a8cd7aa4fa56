#!/usr/bin/env bash
# Reproduce the paper's experiments on one GPU: g1_hard -> g1_soft on a motion, the tracking-only
# ablation through the same two stages, deterministic and 1000-world noisy evaluation, Table II.
#
#   bash tools/reproduce.sh                       # default motion, results in logs/reproduce/default
#   bash tools/reproduce.sh /path/to/bones.csv    # a BONES-SEED clip (e.g. the paper's), or a converted .npz
#
# Re-running the same command continues: finished stages and evaluations are skipped, an
# interrupted training stage resumes from its last checkpoint (resume=<its folder>).
# Environment variables:
#   TRAIN_ARGS / HARD_ARGS / SOFT_ARGS  extra train.py overrides for every / the hard / the soft stages, e.g.
#                                        HARD_ARGS=env.events.start_frame.params.start_frames=<frames>: hard-stage
#                                        start frame drawn over the whole motion (the soft stage keeps the first 6)
#   PLAY_ARGS, STAT_WORLDS               extra play.py overrides; worlds of the noisy evaluation (1000)
#   EXPECTED=1                           also play the soft stage (deterministic and noisy) with the mean of the
#                                        executed action, E[clip(mu + sigma eps)] (play.py expected=true), beside
#                                        the mean action clip(mu): play_g1_soft_expected, stat_g1_soft_expected
#   STAGES="complete ablation"           which reward(s) to train: complete (g1_*), ablation (tracking only);
#                                        robust: the g1_robust task in one stage from scratch, 2000 iterations
#                                        (HARD_ARGS apply), evaluated on the
#                                        soft floor and over tools/robustness.py's grid (STAT_WORLDS a cell,
#                                        labelled with RESULTS' folder name, so that two runs' robustness.json
#                                        go side by side with --grid-from; GRID_ARGS, e.g. "--device cpu
#                                        --steps 5", pass through);
#                                        robust_staged: hard -> randomised, g1_hard with the proprioceptive actor
#                                        (obs=proprio, HARD_ARGS) then g1_robust from it (SOFT_ARGS; the task's
#                                        800 iterations), evaluated alike: how policies/g1_robust_default.pt was made
#   INIT=<checkpoint>                    start the complete-reward hard stage from it (init_checkpoint=), e.g.
#                                        policies/g1_hard_default.pt; the ablation always starts from scratch
#                                        (warm-started from a complete-reward policy it would not be an ablation)
#   DEADLINE=<seconds>                   stop before this much wall-clock has passed (each command gets a timeout);
#                                        exits 75 with what is left to do; re-run to continue (time-limited jobs)
#   RESULTS=<folder>                     where runs, evaluations and table.md go (default logs/reproduce/<motion name>;
#                                        not OUT, which batch systems often export for their own output folder)
#   ONE_PROCESS=0                        train a pair's two stages in two processes; by default (1) the second one
#                                        follows the first in its process (train.py then=), saving a process start,
#                                        where it has not started yet and its overrides hold no quotes
# A CPU smoke run:
#   TRAIN_ARGS="device=cpu agent.num_envs=2 agent.max_iterations=1" PLAY_ARGS="device=cpu video=false" STAT_WORLDS=2 bash tools/reproduce.sh
set -euo pipefail
cd "$(dirname "$0")/.."
MOTION=${1:-default}
NAME=$( [ "$MOTION" = default ] && echo default || basename "${MOTION%.*}" )
RESULTS=${RESULTS:-logs/reproduce/$NAME}
STAGES=${STAGES:-complete ablation}
T0=$SECONDS
for s in $STAGES; do
  case $s in complete|ablation|robust|robust_staged) ;;
    *) echo "[reproduce] unknown stage '$s' in STAGES (known: complete, ablation, robust, robust_staged)" >&2; exit 2 ;; esac
done
if [[ " $STAGES " == *" robust "* && " $STAGES " == *" robust_staged "* ]]; then
  echo "[reproduce] STAGES: robust and robust_staged both train \$RESULTS/robust; give each its own RESULTS" >&2; exit 2
fi
mkdir -p "$RESULTS"

budget() {  # seconds a command may still take (DEADLINE unset: 0 = no limit); fails when under 20 s
  if [ -z "${DEADLINE:-}" ]; then echo 0; return; fi
  local b=$(( DEADLINE - (SECONDS - T0) ))
  if [ $b -lt 20 ]; then
    echo "[reproduce] DEADLINE=${DEADLINE} s reached before: $1; re-run the same command to continue" >&2; return 1
  fi
  echo $b
}
run() {  # run <what> <command...>: within the time budget; a timeout exits 75 (resumable)
  local what=$1; shift
  local b; b=$(budget "$what") || exit 75
  local rc=0 t=$SECONDS
  if [ "$b" = 0 ]; then "$@" || rc=$?; else timeout "$b" "$@" || rc=$?; fi
  echo "[reproduce] $what: $(( SECONDS - t )) s wall-clock (process start to exit, rc=$rc)"
  if [ $rc = 124 ]; then
    echo "[reproduce] DEADLINE=${DEADLINE} s reached during: $what; re-run the same command to continue" >&2; exit 75
  fi
  return $rc
}
source tools/stage_state.sh  # last_iteration, stage_finished
unstarted() {  # unstarted <dir>: no checkpoint yet; a config.yaml of a run killed before its first is moved aside
  [ -z "$(last_iteration "$1")" ] || return 1
  # start again (train.py refuses a folder holding another run's config)
  if [ -f "$1/config.yaml" ]; then mv "$1/config.yaml" "$1/config.unfinished.yaml"; fi
}
NEXT=""  # set by then_next: the then= override the next train() passes on
train() {  # train <dir> <args...>: start, resume if the folder holds checkpoints, skip if finished
  local dir=$1 next=$NEXT; shift
  NEXT=""
  if stage_finished "$dir"; then echo "[reproduce] $dir: finished, skipped"; return; fi
  if ! unstarted "$dir"; then run "$dir" python tools/train.py resume="$dir" ${TRAIN_ARGS:-} ${next:+"$next"}; return; fi
  run "$dir" python tools/train.py checkpoint_dir="$dir" "$@" ${TRAIN_ARGS:-} ${next:+"$next"}
}
then_next() {  # then_next <second dir> <its overrides...>: the next train() trains this stage after its own, in its
  # process (train.py then=; the motion, seed and init checkpoint carry over), unless ONE_PROCESS=0, the stage has
  # started, or its overrides or folder hold a quote or its folder a space (then= is one quoted string): then its own train()
  local dir=$1; shift
  local words="$* checkpoint_dir=$dir ${TRAIN_ARGS:-}"
  if [ "${ONE_PROCESS:-1}" = 1 ] && unstarted "$dir" && [[ "$words" != *[\'\"]* && "$dir" != *" "* ]]; then
    NEXT="then='${words% }'"
  fi
}
play() {  # play <out> <args...>: evaluate once (skipped if its metrics.json exists)
  local out=$1; shift
  if [ -f "$out/metrics.json" ]; then echo "[reproduce] $out: done, skipped"; return; fi
  run "$out" python tools/play.py out="$out" "$@" ${PLAY_ARGS:-}
}
pair() {  # pair <prefix> <hard task> <soft task> [<init checkpoint>]: the two training stages of one reward
  then_next "$RESULTS/${1}_soft" task="$3" ${SOFT_ARGS:-}
  train "$RESULTS/${1}_hard" task="$2" motion="$MOTION" ${4:+init_checkpoint="$4"} ${HARD_ARGS:-}
  train "$RESULTS/${1}_soft" task="$3" motion="$MOTION" init_checkpoint="$RESULTS/${1}_hard" ${SOFT_ARGS:-}
}
for s in $STAGES; do
  case $s in
    complete) pair g1 g1_hard g1_soft "${INIT:-}" ;;
    ablation) if [ -n "${INIT:-}" ]; then echo "[reproduce] INIT=$INIT: complete-reward stage only; the ablation starts from scratch"; fi
              pair track ablation_track_only ablation_track_only_soft ;;
    robust)   # from scratch: the task's own default is the fine-tune of robust_staged (800 iterations)
              train "$RESULTS/robust" task=g1_robust init_checkpoint=null agent.max_iterations=2000 motion="$MOTION" ${HARD_ARGS:-} ;;
    robust_staged)
              then_next "$RESULTS/robust" task=g1_robust ${SOFT_ARGS:-}
              train "$RESULTS/proprio_hard" task=g1_hard obs=proprio motion="$MOTION" ${HARD_ARGS:-}
              train "$RESULTS/robust" task=g1_robust motion="$MOTION" init_checkpoint="$RESULTS/proprio_hard" ${SOFT_ARGS:-} ;;
  esac
done

tables=()
if [[ " $STAGES " == *" ablation "* ]]; then
  play "$RESULTS/play_track_soft" checkpoint="$RESULTS/track_soft" floor=soft label=tracking_only; tables+=("$RESULTS/play_track_soft")
fi
if [[ " $STAGES " == *" complete "* ]]; then
  # the two the targets read first (a DEADLINE may stop the job between them), the hard stage on its floor last
  play "$RESULTS/play_g1_soft" checkpoint="$RESULTS/g1_soft" floor=soft label=complete_reward
  play "$RESULTS/stat_g1_soft" checkpoint="$RESULTS/g1_soft" floor=soft num_envs="${STAT_WORLDS:-1000}" noise=train \
    video=false snapshots=0 label=complete_reward_noisy
  tables+=("$RESULTS/play_g1_soft" "$RESULTS/stat_g1_soft")
  if [ "${EXPECTED:-0}" = 1 ]; then  # the same two with the mean of the executed (clipped) action (play.py expected=)
    play "$RESULTS/play_g1_soft_expected" checkpoint="$RESULTS/g1_soft" floor=soft expected=true \
      label=complete_reward_expected
    play "$RESULTS/stat_g1_soft_expected" checkpoint="$RESULTS/g1_soft" floor=soft num_envs="${STAT_WORLDS:-1000}" \
      noise=train expected=true video=false snapshots=0 label=complete_reward_noisy_expected
    tables+=("$RESULTS/play_g1_soft_expected" "$RESULTS/stat_g1_soft_expected")
  fi
  play "$RESULTS/play_g1_hard" checkpoint="$RESULTS/g1_hard" floor=hard label=g1_hard_on_hard
  tables+=("$RESULTS/play_g1_hard")
fi
if [[ " $STAGES " == *" robust "* || " $STAGES " == *" robust_staged "* ]]; then
  play "$RESULTS/play_robust" checkpoint="$RESULTS/robust" floor=soft label=robust
  play "$RESULTS/stat_robust" checkpoint="$RESULTS/robust" floor=soft num_envs="${STAT_WORLDS:-1000}" noise=train \
    video=false snapshots=0 label=robust_noisy
  tables+=("$RESULTS/play_robust" "$RESULTS/stat_robust")
  if [ -f "$RESULTS/robustness/robustness.json" ]; then echo "[reproduce] $RESULTS/robustness: done, skipped"
  else run "$RESULTS/robustness" python tools/robustness.py --policy "$(basename "$RESULTS")=$RESULTS/robust" \
         --num-envs "${STAT_WORLDS:-1000}" --out "$RESULTS/robustness" ${GRID_ARGS:-}; fi
fi
python tools/compare.py "${tables[@]}" --paper | tee "$RESULTS/table.md"
echo "[reproduce] $RESULTS complete in $(( SECONDS - T0 )) s"
