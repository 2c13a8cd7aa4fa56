# Sourced by tools/reproduce.sh and tools/pack_results.sh: the state of one training stage's run folder.
last_iteration() {  # last_iteration <dir>: iteration of its newest model_<iter>.pt (empty if none)
  { ls "$1"/model_*.pt 2>/dev/null || true; } | sed 's/.*model_//; s/\.pt$//' | sort -n | tail -1
}
stage_finished() {  # stage_finished <dir>: its newest checkpoint has reached its config.yaml's max_iterations
  local last want
  last=$(last_iteration "$1")
  want=$(sed -n 's/^  max_iterations: *//p' "$1/config.yaml" 2>/dev/null | head -1) || true  # no config.yaml: not started
  [ -n "$last" ] && [ -n "$want" ] && [ "$last" -ge $(( want - 1 )) ]
}
