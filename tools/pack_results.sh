#!/usr/bin/env bash
# Pack the small results of finished or interrupted pipelines (tools/study.sh cells, tools/reproduce.sh
# folders) for a time-limited machine's way back: one <cell>.tgz per folder under ROOT, holding its logs,
# configs, metrics and evaluations (files under 3 MB: *.json *.jsonl *.yaml *.md *.csv *.log *.npz) and the
# newest model_<iter>.pt of each training stage, not the older checkpoints, rollouts of many worlds, videos
# or TensorBoard event files. A stage that has reached its max_iterations keeps its weights without the
# optimiser state (a third of the size: enough to play it and to fine-tune from it, as tools/ship_policy.py);
# an unfinished one keeps its whole checkpoint, so resume= continues it.
# The folders are packed newest first (by their newest file), each archive written as .<cell>.tgz.part and renamed
# when whole: a pack cut short by a time limit has brought back the runs that moved last, and no truncated <cell>.tgz.
#
#   bash tools/pack_results.sh logs/study /tmp/back        # -> /tmp/back/default_w8192_seed1.tgz, ...
#   tar xzf /tmp/back/default_w8192_seed1.tgz -C logs/study  # unpack: resume or evaluate as if run here
set -euo pipefail
if [ $# -ne 2 ]; then echo "usage: bash tools/pack_results.sh <results root, e.g. logs/study> <output folder>" >&2; exit 2; fi
ROOT=$1 DEST=$2
if [ ! -d "$ROOT" ]; then echo "[pack] $ROOT is not a folder" >&2; exit 2; fi
mkdir -p "$DEST"
DEST=$(cd "$DEST" && pwd)
SLIM=$(mktemp -d)
trap 'rm -rf "$SLIM"' EXIT
cd "$(dirname "$0")/.." && REPO=$PWD && cd - > /dev/null
source "$REPO/tools/stage_state.sh"  # last_iteration, stage_finished
n=0
newest_first() {  # the folders under $1, the one holding the newest file first
  local d
  for d in "$1"/*/; do
    [ -d "$d" ] || continue
    printf '%s\t%s\n' "$(find "$d" -type f -printf '%T@\n' | sort -n | tail -1)" "$d"
  done | sort -t$'\t' -k1,1gr | cut -f2-
}
while IFS= read -r d <&3; do  # fd 3: the commands inside may read stdin
  c=$(basename "$d") list=$(mktemp)
  (cd "$ROOT" && find "$c" -maxdepth 1 -type f -size -3M
   find "$c" -mindepth 2 -type f -size -3M \( -name '*.json' -o -name '*.jsonl' -o -name '*.yaml' -o -name '*.md' \
        -o -name '*.csv' -o -name '*.log' -o -name '*.npz' \)) | sort > "$list"
  slim=()
  for s in "$d"*/; do
    m=$(last_iteration "${s%/}")
    [ -n "$m" ] || continue
    rel="$c/$(basename "$s")/model_$m.pt"
    if stage_finished "${s%/}"; then  # finished: weights only
      mkdir -p "$SLIM/$(dirname "$rel")"
      PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}" python -c "import sys; from standup.jobs.training import strip_checkpoint; strip_checkpoint(sys.argv[1], sys.argv[2])" "$ROOT/$rel" "$SLIM/$rel"
      slim+=("$rel")
    else
      echo "$rel" >> "$list"
    fi
  done
  tar cf "$SLIM/$c.tar" -C "$ROOT" -T "$list"
  if [ ${#slim[@]} -gt 0 ]; then tar rf "$SLIM/$c.tar" -C "$SLIM" "${slim[@]}"; fi
  gzip -c "$SLIM/$c.tar" > "$DEST/.$c.tgz.part" && mv "$DEST/.$c.tgz.part" "$DEST/$c.tgz"; rm -f "$SLIM/$c.tar"
  echo "[pack] $DEST/$c.tgz: $(( $(wc -l < "$list") + ${#slim[@]} )) files (${#slim[@]} finished stages as weights only), $(du -h "$DEST/$c.tgz" | cut -f1)"
  rm -f "$list"; n=$((n + 1))
done 3< <(newest_first "$ROOT")
if [ $n = 0 ]; then echo "[pack] nothing under $ROOT" >&2; exit 1; fi
