#!/usr/bin/env bash
# Every scene file under examples/ validates and every sweep file expands:
# the commands docs/reproduction.md and docs/operations.md print must run.
set -uo pipefail
bin="$(realpath "$1")"; root="$(realpath "$2")"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
fail=0; scenes=0; sweeps=0
for f in "$root"/examples/*/*.toml; do
  if grep -q '^\[sweep\]' "$f"; then
    sweeps=$((sweeps + 1))
    out="$tmp/$(basename "$f" .toml)"
    if ! (cd "$tmp" && "$bin" sweep "$f" --out "$out" --dry-run > "$out.log" 2>&1); then
      echo "sweep file does not expand: $f"; tail -5 "$out.log"; fail=1
    fi
  else
    scenes=$((scenes + 1))
    if ! "$bin" validate "$f" > "$tmp/validate.log" 2>&1; then
      echo "scene does not validate: $f"; tail -5 "$tmp/validate.log"; fail=1
    fi
  fi
done
echo "$scenes scenes validated, $sweeps sweep files expanded"
[ "$scenes" -gt 0 ] && [ "$sweeps" -gt 0 ] || { echo "no examples found under $root/examples"; exit 1; }
exit "$fail"
