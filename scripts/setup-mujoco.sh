#!/usr/bin/env bash
# Install MuJoCo 3.17.0 for bfa from its PyPI wheel (the only network source used).
#
# Result: .mujoco/lib/libmujoco.so.3.17.0 and the link libmujoco.so, which the build finds
# through MUJOCO_DYNAMIC_LINK_DIR (.cargo/config.toml) and `bfa` finds through an rpath
# (build.rs). Running it again is a no-op once the library is in place and checks out.
set -euo pipefail

MJ_VERSION=3.17.0
# The wheel is pinned by platform and ABI so the same file (and sha256) comes every time.
WHEEL=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
WHEEL_SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
LIB=libmujoco.so.${MJ_VERSION}

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$root/.mujoco"
lib_dir="$dest/lib"
cache="$dest/wheel"

fail() {
  echo "setup-mujoco: $*" >&2
  echo "setup-mujoco: fix the cause above and run scripts/setup-mujoco.sh again (it is safe to repeat)." >&2
  exit 1
}

if [ -f "$lib_dir/$LIB" ] && [ -L "$lib_dir/libmujoco.so" ] && [ -f "$lib_dir/.sha256-ok" ]; then
  exit 0 # already installed
fi

case "$(uname -sm)" in
  "Linux x86_64") ;;
  *) fail "this script knows the MuJoCo wheel for Linux x86_64 only (found: $(uname -sm)).
  Install MuJoCo ${MJ_VERSION} yourself and set MUJOCO_DYNAMIC_LINK_DIR to its lib/ folder." ;;
esac

PY="${PYTHON:-python3}"
command -v "$PY" >/dev/null || fail "python3 not found; it is needed to fetch the wheel with pip (set PYTHON=... to choose one)."
"$PY" -m pip --version >/dev/null 2>&1 || fail "pip is not available for $PY (try: $PY -m ensurepip --upgrade)."

mkdir -p "$cache" "$lib_dir"
if [ ! -f "$cache/$WHEEL" ]; then
  echo "setup-mujoco: downloading mujoco==${MJ_VERSION} wheel from PyPI ..." >&2
  "$PY" -m pip download --quiet --disable-pip-version-check "mujoco==${MJ_VERSION}" \
    --no-deps --only-binary=:all: --implementation cp --python-version 3.11 --abi cp311 \
    --platform manylinux_2_28_x86_64 -d "$cache" \
    || fail "pip could not download mujoco==${MJ_VERSION} (is PyPI reachable? a proxy set in pip.conf?)."
fi
[ -f "$cache/$WHEEL" ] || fail "pip saved a different wheel than $WHEEL: $(ls "$cache")"

got="$("$PY" -c 'import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$cache/$WHEEL")"
if [ "$got" != "$WHEEL_SHA256" ]; then
  rm -f "$cache/$WHEEL"
  fail "sha256 mismatch for $WHEEL: expected $WHEEL_SHA256, got $got (the file was removed)."
fi

"$PY" - "$cache/$WHEEL" "$lib_dir" "$LIB" <<'PYEOF' || fail "could not extract $LIB from the wheel."
import sys, zipfile, os, shutil
wheel, lib_dir, lib = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    with z.open("mujoco/" + lib) as src, open(os.path.join(lib_dir, lib + ".tmp"), "wb") as dst:
        shutil.copyfileobj(src, dst)
os.replace(os.path.join(lib_dir, lib + ".tmp"), os.path.join(lib_dir, lib))
PYEOF
ln -sfn "$LIB" "$lib_dir/libmujoco.so"
ln -sfn "$LIB" "$lib_dir/libmujoco.so.3"
echo "$WHEEL_SHA256  $WHEEL" > "$lib_dir/.sha256-ok"
echo "setup-mujoco: MuJoCo ${MJ_VERSION} installed in $lib_dir" >&2
