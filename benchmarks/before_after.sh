#!/usr/bin/env bash
# Time the update at an earlier revision and at the working tree, with the same benchmark script, one after the
# other on the same machine:   bash benchmarks/before_after.sh REV [update_throughput.py flags...]
# REV must have sb3_core/precision.py (the script reads the encoder precision from the model).
set -euo pipefail
rev="$1"; shift
root="$(cd "$(dirname "$0")/.." && pwd)"
before="$(mktemp -d)/before"
git -C "$root" worktree add -q --detach "$before" "$rev"
trap 'git -C "$root" worktree remove --force "$before"' EXIT
echo "== before: $(git -C "$root" log -1 --format='%h %s' "$rev" | cut -c1-100)"
PYTHONPATH="$before" python "$root/benchmarks/update_throughput.py" "$@"
echo
echo "== after: working tree at $(git -C "$root" log -1 --format='%h' HEAD)"
PYTHONPATH="$root" python "$root/benchmarks/update_throughput.py" "$@"
