#!/usr/bin/env bash
# Check bfa's recordings with Rerun's own verifier (`rerun rrd verify` from rerun-sdk 0.36.3,
# installed with pip into .rerun-venv/, ignored by git). Records a plan with its report and a
# no-path verdict, then verifies both. Needs the release binary (make builds it first).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bfa="${BFA:-${CARGO_TARGET_DIR:-$HOME/.cache/bfa-target}/release/bfa}"
venv="$root/.rerun-venv"
if [ ! -x "$venv/bin/rerun" ]; then
  echo "verify-recordings: installing rerun-sdk==0.36.3 into .rerun-venv ..." >&2
  python3 -m venv "$venv" || { echo "verify-recordings: python3 -m venv failed (install python3-venv)" >&2; exit 1; }
  "$venv/bin/pip" install --quiet --disable-pip-version-check rerun-sdk==0.36.3 \
    || { echo "verify-recordings: pip could not install rerun-sdk==0.36.3" >&2; exit 1; }
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
m="$root/models/fig5_corridor_8arms.xml"
"$bfa" plan "$m" --out "$out/p.json" --quiet
"$bfa" validate "$m" "$out/p.json" --report "$out/r.json" >/dev/null || true # self contacts expected
"$bfa" record "$m" "$out/p.json" --report "$out/r.json" --save "$out/plan.rrd" 2>/dev/null
n="$root/models/spatial_6arms_nopath.xml"
"$bfa" plan "$n" --out "$out/np.json" --quiet 2>/dev/null || [ $? -eq 3 ]
"$bfa" record "$n" "$out/np.json" --save "$out/nopath.rrd" 2>/dev/null
"$venv/bin/rerun" rrd verify "$out/plan.rrd" "$out/nopath.rrd"
