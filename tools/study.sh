#!/usr/bin/env bash
# The human-demonstration study (issue: the authors' clip with the paper's protocol): each cell is one
# tools/reproduce.sh pipeline (hard -> soft -> deterministic + 1000-world noisy evaluation), all cells side
# by side on one GPU, each in its own results folder. Re-running the same command continues every cell
# (reproduce.sh resumes and skips what is done), so it fits time-limited jobs with DEADLINE.
#
#   CLIP=clip_bal.npz bash tools/study.sh                         # every cell, seed 1
#   CELLS="paper ssc" SEEDS="1 2" DEADLINE=540 bash tools/study.sh  # two cells, two seeds, stop after 540 s
#
# The clip as converted, once per preprocessing (python tools/convert_motion.py <clip.csv> <out>.npz --height H):
#   CLIP (clip_bal.npz, H=balanced), CLIP_GROUND (clip_ground.npz, H=ground), CLIP_NONE (clip_none.npz, H=none:
#   the authors' alignment, translation and rotation onto the 'fallen' keyframe only).
# Cells (hard-stage settings; the soft stage and the evaluations always start from the first frames):
#   default   the project's default motion, the paper's protocol (re-ships policies/g1_*_default)
#   ablation  the default motion, tracking reward only (re-ships policies/ablation_track_only_soft)
#   paper     the clip (balanced), start frame from its first 6 frames (the paper)
#   rsi       start frame drawn over the whole clip (reference-state initialisation; start=whole)
#   ssc       start-state curriculum: the whole clip at first, the first 6 frames from 70 % of training on
#             (start=curriculum; tasks/mdp_tables.py START_STATES)
#   ssc_hold  the same, holding the whole clip until 60 % of training, the first 6 frames from 90 % on
#             (start={name:curriculum,hold:0.6,until:0.9}; ssc, seed 1, narrowed the starts before the policy
#             held the upright frames, and RSI on the clip stood up from its late frames only from ~40 % on)
#   reverse   reverse curriculum: starts from the last 25 % of the clip at first, the first start frame moved to
#             frame 0 by 70 % of training (start=reverse; the RSI policy, seed 1, stood from frame 525 on and
#             not from 500: it learned the clip's end and not the lift off the hip)
#   ground    preprocessing: height=ground instead of balanced       authors  preprocessing: height=none
#   mb48      PPO: 48 minibatches of 2048 samples (the paper's SB3 minibatch; ~12x the gradient steps), both stages
#   fixedlr   PPO: fixed learning rate 3e-4 in the hard stage instead of KL-adaptive
#   fric06    contact: floor friction 0.6 (the authors' foot friction), both stages
#   nohand    contact: the hands collide with nothing (env.robot.visual_only; the authors' rubber hand is a
#             visual mesh), both stages and the evaluations (they read the run's config)
#   track     the tracking-only ablation on the clip (the paper's ablation is on the clip)
#   robust    the g1_robust task on the default motion (issue: beyond the paper) in one stage from scratch, 2000
#             iterations, evaluated on the soft floor and over tools/robustness.py's grid (STAGES=robust of
#             reproduce.sh; seed 1 still lay on the floor at iteration 740)
#   robust_staged  hard -> randomised: g1_hard with the proprioceptive actor (obs=proprio), then g1_robust from it
#             for the task's 800 iterations (78.6 M samples: a fine-tune from a standing policy, its ranges widening
#             over those 800; STAGES=robust_staged): how policies/g1_robust_default.pt was made (seed 1)
#   robust_push  robust_staged with the push range at its full 0-0.5 m/s from half-way through the robust stage on
#             (widen_range until=0.5) instead of only at its end: the shipped policy holds 79 % under a 0.5 m/s
#             push and >= 97.8 % in every other grid cell. Its stage 1 may be the shipped one:
#             mkdir -p logs/study/robust_push_seed1/proprio_hard; cp policies/g1_hard_proprio_default.pt
#             logs/study/robust_push_seed1/proprio_hard/model_719.pt; cp policies/g1_hard_proprio_default.yaml
#             logs/study/robust_push_seed1/proprio_hard/config.yaml
#   robust_push_wide  robust_push with pushes of 0-0.75 m/s (1.5x the grid's 0.5) at phases 0.2-1.0 (rising, and
#             standing through the hold) instead of 0-0.5 m/s at 0.2-0.8: the shipped policy fell under a 0.5 m/s
#             push at phase 0.8 in 9 of 50 worlds and under 0.3 m/s in 6 (outside its training window). Stage 1 as
#             robust_push (copy the shipped one into logs/study/robust_push_wide_seed<s>/proprio_hard)
#   robust_hist  robust_push_wide with the actor's observation stacked over its last 5 policy steps
#             (env.observations.policy.history=5: it observes no velocity, a history lets it infer the push's);
#             stage 2 starts from the shipped stage 1 widened to the history (standup.checkpoint.widen_actor_history)
#   robust_hist_only  robust_staged with that 5-step history and the task's own pushes (0-0.5 m/s, phases 0.2-0.8):
#             robust_hist (both changes at once, seed 1) fell below 95 % in three grid cells (the push 64 % against
#             the shipped 79 %, friction 1.0 on the 0.02 s and 0.2 s floors 90 % and 84 %); this cell and
#             robust_push_wide tell the two changes apart
#   robust_ent  robust_staged with the robust stage's entropy bonus at 0.001 (the soft stage's) instead of 0.003:
#             actions are clipped to [-1, 1], so past std ~1 the bonus raises the std at little cost to the
#             return; the shipped policy's action std (mean of 29) rose from 1.06 to 1.89 over its 800 iterations
#   fast_rsi, fast_ssc, fast_rev  the speed issue's time to standing: the default motion with the hard stage
#             shortened to FAST_HARD iterations (default 360, half of g1_hard's; FAST_SOFT, if set, shortens the
#             soft stage's 100 too),
#             the hard stage's start frames drawn over the whole motion (start=whole), narrowed from it to the first
#             6 frames by 70 % of training (start=curriculum), or from its last quarter back to frame 0 (start=reverse);
#             the soft stage and the evaluations start from the first frames (results: policies/README.md, 2026-12-24)
#   fast_ssc_8k  fast_ssc at 8192 worlds x 12 steps a rollout (every stage): the same samples an iteration, the same
#             minibatches and iterations, so the same PPO updates, with twice the worlds stepped at once; not
#             WORLDS=8192, which halves the iterations
#   fast_ssc_8k_sf  fast_ssc_8k with the sync-free PPO update and TF32 matmuls for actor and critic
#             (agent.sync_free_update=true agent.matmul_precision=high, every stage): the update's two levers of the
#             README's "Throughput", in a training. It and the cells below are written as recipe=fast
#             (tasks/recipes.py) with their changes to it, each stage's iterations named (the recipe's changed since)
#   fast_ssc_8k_sf_std08, fast_ssc_8k_sf_ent  fast_ssc_8k_sf with a narrower exploration noise out of the hard stage:
#             its action std starting at 0.8 (agent.init_noise_std, 1.0 in the tasks: ~0.82 is where g1_hard's 720
#             iterations end), or its entropy bonus at 0.001 (the soft stage's) instead of 0.003. fast_ssc_8k_sf seed 1
#             (H100, 2026-12-24) stood on the hard floor from iteration 325, its std still 1.01 (mean of 29) at 359;
#             the soft stage that starts from it stood with sampled actions (16 of 16 worlds) and fell with the mean
#             action (0 of 1000): these cells test whether a narrower std out of the hard stage keeps the mean standing
#   fast_ssc_8k_sf_std08_s200, fast_ssc_8k_sf_std08_h260s200  fast_ssc_8k_sf_std08 with a soft stage of 200 iterations
#             (FAST_SOFT does not change it), after the hard stage's 360 (FAST_HARD) or 260: fast_ssc_8k_sf_std08 (H100,
#             2026-12-24, two seeds) ended its 100 soft iterations standing in one seed and falling in the other, and
#             every fast run's success swung between ~0 and ~100 % from one played checkpoint to the next, on either
#             floor: do more soft iterations settle the mean action, and can the hard stage give them up?
#   fast_ssc_8k_sf_std08_cap  fast_ssc_8k_sf_std08 with a ceiling on the soft stage's action std (agent.std_max:
#             1.0 until half-way, then down to 0.3 at its end; standup/jobs/std_schedule.py): the two fast soft
#             policies that fell with the mean action stood with sampled ones (63 of 64, 32 of 32 worlds)
#   fast      recipe=fast as tasks/recipes.py has it now, nothing else (since 2026-12-24, thirty-sixth session:
#             fast_ssc_8k_sf_std08_h260s200, which stood in both seeds; FAST_HARD and FAST_SOFT do not change it)
#   fast_h360 recipe=fast with a hard stage of 360 iterations instead of its 260: the hard stage's own policy fell on
#             hard in seeds 1, 4 and 5 of five (2026-12-24/25); fast_ssc_8k_sf (its std from 1.0, not 0.8) stood on
#             the hard floor from iteration 325 of its 360
#   fast_clip the same recipe on the clip (CLIP): the human-demonstration issue asks for one default for both
#   roll      the second shipped motion (motions/roll_standup.csv: roll onto the front, hands and knees, rise), the
#             paper's protocol like default; the issue asks for it trained the same way and shipped if it stands
# WORLDS=N (the tasks' num_envs: 4096) trains every stage at N worlds with the same samples and the same
#   minibatch size: iterations / (N/4096), minibatches x (N/4096), read from the task configs; results go to
#   <cell>_w<N>_seed<s> (the speed issue's larger-batch lever; N a multiple of 4096). WORLDS=8192, default cell, seed 1:
#   never stood where 4096 worlds did (policies/README.md, 2026-12-21).
# MPS=auto|on|off (auto): the cells under CUDA MPS where nvidia-cuda-mps-control is on PATH (standup/jobs/mps.py:
#   side by side, their kernels share the card instead of taking turns; a daemon started here is stopped at the end,
#   one already running is left alone: for several studies at once, `python -m standup.jobs.mps start` first).
# RESULTS_ROOT (logs/study), TRAIN_ARGS / PLAY_ARGS / STAT_WORLDS / EXPECTED pass through to reproduce.sh; DRY=1 prints
# each cell's reproduce.sh command instead of running it.
set -uo pipefail
cd "$(dirname "$0")/.."
CELLS=${CELLS:-default ablation paper rsi ssc}
SEEDS=${SEEDS:-1}
ROOT=${RESULTS_ROOT:-logs/study}
CLIP=${CLIP:-clip_bal.npz}
# the fast_* cells' stages as they were studied (2026-12-24): a hard stage of 360 iterations unless FAST_HARD, the
# soft stage's own 100 unless FAST_SOFT; the fast recipe (tasks/recipes.py) has since changed its own (cell fast)
FAST="agent.max_iterations=${FAST_HARD:-360}" FAST_S="agent.max_iterations=${FAST_SOFT:-100}"
mkdir -p "$ROOT"
SCALE_HARD="" SCALE_SOFT="" SCALE_EVERY="" TAG=""
if [ -n "${WORLDS:-}" ]; then  # the task configs' worlds, iterations and minibatches, scaled to WORLDS
  read -r SCALE_HARD SCALE_SOFT SCALE_EVERY < <(python - "$WORLDS" <<'PY'
import sys
from tasks import make_task
hard, soft, n = make_task("g1_hard").agent, make_task("g1_soft").agent, int(sys.argv[1])
k, r = divmod(n, hard.num_envs)
if r or k < 1 or soft.num_envs != hard.num_envs:
    sys.exit(f"[study] WORLDS={n} must be a multiple of the tasks' {hard.num_envs} worlds")
print(f"agent.max_iterations={hard.max_iterations // k} agent.max_iterations={soft.max_iterations // k} "
      f"agent.num_envs={n},agent.num_mini_batches={hard.num_mini_batches * k}")
PY
) || exit 2
  SCALE_EVERY=${SCALE_EVERY//,/ }; TAG="_w$WORLDS"
fi
KNOWN="default ablation paper rsi ssc ssc_hold reverse ground authors mb48 fixedlr fric06 nohand track roll robust robust_staged robust_push robust_push_wide robust_hist robust_hist_only robust_ent fast_rsi fast_ssc fast_rev fast_ssc_8k fast_ssc_8k_sf fast_ssc_8k_sf_std08 fast_ssc_8k_sf_ent fast_ssc_8k_sf_std08_s200 fast_ssc_8k_sf_std08_h260s200 fast_ssc_8k_sf_std08_cap fast fast_h360 fast_clip"  # the cells below
cell() {  # cell <name> -> "<motion>|<stages>|<hard-stage args>|<soft-stage args>|<every-stage args>"
  case $1 in
    default)  echo "default|complete|||" ;;
    ablation) echo "default|ablation|||" ;;
    paper)    echo "$CLIP|complete|||" ;;
    rsi)      echo "$CLIP|complete|start=whole||" ;;
    ssc)      echo "$CLIP|complete|start=curriculum||" ;;
    ssc_hold) echo "$CLIP|complete|start={name:curriculum,hold:0.6,until:0.9}||" ;;
    reverse)  echo "$CLIP|complete|start=reverse||" ;;
    ground)   echo "${CLIP_GROUND:-clip_ground.npz}|complete|||" ;;
    authors)  echo "${CLIP_NONE:-clip_none.npz}|complete|||" ;;
    mb48)     echo "$CLIP|complete|||agent.num_mini_batches=48" ;;
    fixedlr)  echo "$CLIP|complete|agent.schedule=fixed||" ;;
    fric06)   echo "$CLIP|complete|||env.floor.friction=[0.6,0.005,0.0001]" ;;
    nohand)   echo "$CLIP|complete|||env.robot.visual_only=[left_hand_collision,right_hand_collision]" ;;
    track)    echo "$CLIP|ablation|||" ;;
    roll)     echo "motions/roll_standup.csv|complete|||" ;;
    robust)   echo "default|robust|||" ;;
    robust_staged) echo "default|robust_staged|||" ;;
    robust_push) echo "default|robust_staged||+env.curriculum.push.params.until=0.5|" ;;
    robust_push_wide) echo "default|robust_staged||+env.curriculum.push.params.until=0.5 env.curriculum.push.params.end=[0.0,0.75] env.events.push.params.speed_range=[0.0,0.75] env.events.push.params.phase_range=[0.2,1.0]|" ;;
    robust_hist) echo "default|robust_staged||+env.curriculum.push.params.until=0.5 env.curriculum.push.params.end=[0.0,0.75] env.events.push.params.speed_range=[0.0,0.75] env.events.push.params.phase_range=[0.2,1.0] env.observations.policy.history=5|" ;;
    robust_hist_only) echo "default|robust_staged||env.observations.policy.history=5|" ;;
    robust_ent) echo "default|robust_staged||agent.entropy_coef=0.001|" ;;
    fast_rsi) echo "default|complete|$FAST start=whole|$FAST_S|" ;;
    fast_ssc) echo "default|complete|$FAST start=curriculum|$FAST_S|" ;;
    fast_rev) echo "default|complete|$FAST start=reverse|$FAST_S|" ;;
    fast_ssc_8k) echo "default|complete|$FAST start=curriculum|$FAST_S|agent.num_envs=8192 agent.num_steps_per_env=12" ;;
    fast_ssc_8k_sf) echo "default|complete|$FAST agent.init_noise_std=1.0|$FAST_S|recipe=fast" ;;
    fast_ssc_8k_sf_std08) echo "default|complete|$FAST|$FAST_S|recipe=fast" ;;
    fast_ssc_8k_sf_ent) echo "default|complete|$FAST agent.init_noise_std=1.0 agent.entropy_coef=0.001|$FAST_S|recipe=fast" ;;
    fast_ssc_8k_sf_std08_cap) echo "default|complete|$FAST|$FAST_S agent.std_max=[[0.5,1.0],[1.0,0.3]]|recipe=fast" ;;
    fast_ssc_8k_sf_std08_s200) echo "default|complete|$FAST|agent.max_iterations=200|recipe=fast" ;;
    fast_ssc_8k_sf_std08_h260s200) echo "default|complete|agent.max_iterations=260|agent.max_iterations=200|recipe=fast" ;;
    fast)     echo "default|complete|||recipe=fast" ;;
    fast_h360) echo "default|complete|agent.max_iterations=360||recipe=fast" ;;
    fast_clip) echo "$CLIP|complete|||recipe=fast" ;;
    *) echo "[study] unknown cell '$1' (known: $KNOWN)" >&2
       return 2 ;;
  esac
}
for c in $CELLS; do  # every cell known and its motion there before anything starts
  spec=$(cell "$c") || exit 2
  if [ -n "${WORLDS:-}" ] && [[ $spec == *"|robust"* ]]; then  # the scaled iterations are g1_hard's and g1_soft's
    echo "[study] WORLDS=$WORLDS scales the paper's two stages; $c trains g1_robust: run it without WORLDS" >&2; exit 2
  fi
  motion=${spec%%|*}
  if [ "$motion" != default ] && [ ! -f "$motion" ]; then echo "[study] $c: CLIP=$motion not found" >&2; exit 2; fi
done
MPS_STARTED=""
trap '[ -n "$MPS_STARTED" ] && python -m standup.jobs.mps stop' EXIT
if [ -z "${DRY:-}" ] && [ "${MPS:-auto}" != off ]; then
  case ${MPS:-auto} in auto|on) ;; *) echo "[study] MPS=$MPS: expected auto, on or off" >&2; exit 2 ;; esac
  if state=$(python -m standup.jobs.mps start); then
    echo "[study] CUDA MPS: $state"; [ "$state" = started ] && MPS_STARTED=1
  elif [ "${MPS:-auto}" = on ]; then
    exit 2
  fi
fi
pids=()
for c in $CELLS; do
  spec=$(cell "$c")
  IFS='|' read -r motion stages hard soft every <<< "$spec"
  # the scaled settings first, so that a cell's own setting of the same key (e.g. mb48's minibatches) wins
  hard="${SCALE_HARD:+$SCALE_HARD }$hard"; soft="${SCALE_SOFT:+$SCALE_SOFT }$soft"; every="${SCALE_EVERY:+$SCALE_EVERY }$every"
  hard=${hard% }; soft=${soft% }; every=${every% }; hard=${hard# }; soft=${soft# }; every=${every# }
  for s in $SEEDS; do
    out="$ROOT/${c}${TAG}_seed$s"
    if [ -n "${DRY:-}" ]; then
      echo "STAGES=\"$stages\" RESULTS=$out HARD_ARGS=\"$hard\" SOFT_ARGS=\"$soft\" TRAIN_ARGS=\"seed=$s logger=jsonl $every\" bash tools/reproduce.sh $motion"
      continue
    fi
    mkdir -p "$out"
    ( STAGES="$stages" RESULTS="$out" HARD_ARGS="$hard" SOFT_ARGS="$soft" TRAIN_ARGS="seed=$s logger=jsonl $every ${TRAIN_ARGS:-}" \
        PLAY_ARGS="video=false snapshots=0 plots=false ${PLAY_ARGS:-}" bash tools/reproduce.sh "$motion" >> "$out/study.log" 2>&1
      echo "[study] $c seed $s: rc=$?" >> "$out/study.log" ) &
    pids+=($!)
    sleep "${STAGGER:-20}"  # the first pipeline compiles the Warp kernels into the shared cache
  done
done
[ -n "${DRY:-}" ] && exit 0
rc=0
for p in "${pids[@]}"; do wait "$p" || rc=1; done
for f in "$ROOT"/*/study.log; do tail -1 "$f"; done
exit $rc
