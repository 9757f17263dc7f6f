#!/usr/bin/env bash
# `make test-blender`: PainAnim's acceptance test in the real Blender 5.2 LTS (Debian sid root).
#
#   1. builds the sid root if needed (setup.sh; cached in .cache/sid-blender);
#   2. builds the extension zip (`make package`, or Blender's extension CLI when the repo
#      has no Makefile target) unless $PAINANIM_ZIP names one;
#   3. stages the zip, tests/real_blender, sample_bvh/ and the tools in <root>/work/run,
#      mounts /proc and /dev into the root (always unmounted again by the EXIT trap);
#   4. installs the zip with `blender --command extension install-file` into a fresh HOME;
#   5. runs, each in real Blender: the background tests (pytest inside `blender -b`),
#      the batch-command tests (`blender -c painanim ...`, from pytest inside Blender),
#      the clicked UI test on Xvfb (ui_driver.py + ui_startup.py) and two negative
#      controls that must be caught: (a) a patched copy of the zip whose bake_pain
#      raises (break_operator.py, rebuilt by Blender's extension builder, installed into
#      a second HOME) and (b) bake_pain replaced by a no-op in the running Blender;
#   6. copies screenshots and logs to out/ui/ (controls: out/ui/broken/, out/ui/broken-noop/)
#      and exits non-zero if any step failed.  Nothing is skipped to make a run pass.
#
# Environment: PAINANIM_ZIP (use this zip), PAINANIM_SID_ROOT (root folder),
#   PAINANIM_RB_STEPS (default "bg cli ui negative"; "bench" adds the import speed vs
#   Blender 5.2's own importer and a re-bake, reported, not enforced),
#   PAINANIM_RB_PYTEST_ARGS (extra args).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=common.sh
. "$HERE/common.sh"

STEPS="${PAINANIM_RB_STEPS:-bg cli ui negative}"
T_START=$SECONDS
[[ $EUID -eq 0 ]] || die "run.sh needs root (chroot and mount)"

# ---------------------------------------------------------------- 1. the root
bash "$HERE/setup.sh" || die "the sid root could not be set up (see above)"

# ---------------------------------------------------------------- 2. the zip
VERSION="$(sed -n 's/^version *= *"\(.*\)"/\1/p' "$REPO/blender_manifest.toml" 2>/dev/null || true)"
[[ -n "$VERSION" ]] || die "no version in $REPO/blender_manifest.toml"
if [[ -n "${PAINANIM_ZIP:-}" ]]; then
  ZIP="$(realpath "$PAINANIM_ZIP")"
elif [[ -f "$REPO/Makefile" ]] && grep -q '^package:' "$REPO/Makefile"; then
  log "make package"
  make -s -C "$REPO" package >/dev/null || die "make package failed"
  ZIP="$REPO/dist/painanim-$VERSION.zip"
else
  EXT_CLI="$(find "$REPO"/.venv* -name blender_ext.py -path '*bl_pkg/cli/*' 2>/dev/null | head -n 1)"
  [[ -n "$EXT_CLI" ]] || die "no Makefile package target and no bl_pkg/cli/blender_ext.py in .venv*"
  ZIPDIR="$(mktemp -d /tmp/painanim-dist.XXXXXX)"
  "$REPO/.venv/bin/python" "$EXT_CLI" build --source-dir "$REPO" --output-dir "$ZIPDIR" >/dev/null ||
    die "building the extension zip failed"
  ZIP="$ZIPDIR/painanim-$VERSION.zip"
fi
[[ -f "$ZIP" ]] || die "extension zip $ZIP was not built"
log "extension zip: $ZIP"

# ---------------------------------------------------------------- 3. stage + mount
exec 8>"$ROOT.lock"
flock -w 1800 8 || die "another real-Blender run holds $ROOT.lock"

RUN_IN=/work/run                 # as seen inside the root
RUN="$ROOT$RUN_IN"
OUT_UI="$REPO/out/ui"

# Processes still running inside the root (ours: the lock keeps other runs out).
root_pids() {
  local p
  for p in /proc/[0-9]*; do
    [[ "$(readlink "$p/root" 2>/dev/null)" == "$ROOT" ]] && echo "${p#/proc/}"
  done
  return 0
}
STEP_PID=
cleanup() {
  local rc=$? pids
  [[ -z "$STEP_PID" ]] || kill "$STEP_PID" 2>/dev/null || true
  pids="$(root_pids)"
  if [[ -n "$pids" ]]; then
    log "stopping leftover processes in the root: $(echo $pids)"
    kill $pids 2>/dev/null || true
    sleep 2
    pids="$(root_pids)"
    [[ -z "$pids" ]] || kill -9 $pids 2>/dev/null || true
  fi
  unmount_root || rc=1
  [[ -z "${ZIPDIR:-}" ]] || rm -rf "$ZIPDIR"
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ -z "$(mounts_under_root)" ]] || unmount_root || die "stale mounts under $ROOT"
rm -rf --one-file-system "$RUN"
mkdir -p "$RUN/tools" "$RUN/home" "$RUN/tmp" "$RUN/out"
cp "$ZIP" "$RUN/"
cp "$HERE"/*.py "$RUN/tools/"
cp -r "$REPO/tests/real_blender" "$RUN/tests"
[[ -d "$REPO/sample_bvh" ]] || die "no sample_bvh/ in $REPO"
cp -r "$REPO/sample_bvh" "$RUN/sample_bvh"
mount_root

# The command prefix that runs something inside the root, clean environment, HOME=$1.
root_cmd() {
  ROOT_CMD=(chroot "$ROOT" env -i
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
    HOME="$1" TMPDIR="$RUN_IN/tmp" LANG=C.UTF-8 LC_ALL=C.UTF-8
    PAINANIM_SAMPLES="$RUN_IN/sample_bvh" PAINANIM_EXPECT_VERSION="$VERSION" PYTHONDONTWRITEBYTECODE=1)
}
root_cmd "$RUN_IN/home"
IN_ROOT=("${ROOT_CMD[@]}")

declare -a RESULTS=()
FAILED=0
record() { # name rc seconds
  local verdict=PASS
  [[ $2 -eq 0 ]] || { verdict="FAIL (exit $2)"; FAILED=1; }
  RESULTS+=("$(printf '%-34s %-14s %5ss' "$1" "$verdict" "$3")")
  log "$1: $verdict in $3 s"
}

# ---------------------------------------------------------------- 4. install
t=$SECONDS
install_log="$RUN/out/install.log"
set +e
"${IN_ROOT[@]}" blender --command extension install-file -r user_default -e "$RUN_IN/$(basename "$ZIP")" \
  >"$install_log" 2>&1
rc=$?
set -e
cat "$install_log" >&2
if ! grep -q 'Installed "painanim"' "$install_log"; then [[ $rc -ne 0 ]] || rc=1; fi
record "install + enable the zip" "$rc" $((SECONDS - t))
[[ $rc -eq 0 ]] || die "installing $ZIP into Blender failed (see above)"

run_step() { # name timeout command...
  local name=$1 to=$2 t=$SECONDS rc
  shift 2
  log "== $name"
  set +e
  # In the background + wait: a TERM/INT to this script runs the traps at once
  # (bash defers traps while a foreground child runs).
  timeout -k 20 "$to" "$@" &
  STEP_PID=$!
  wait "$STEP_PID"
  rc=$?
  STEP_PID=
  set -e
  [[ $rc -eq 124 ]] && log "$name: timed out after $to s"
  record "$name" "$rc" $((SECONDS - t))
  return 0
}

PYTEST_ARGS=(-q -rfE --tb=short ${PAINANIM_RB_PYTEST_ARGS:-})
want() { [[ " $STEPS " == *" $1 "* ]]; }

# ---------------------------------------------------------------- 5. tests
if want bg; then
  run_step "background tests (blender -b)" 900 "${IN_ROOT[@]}" blender -b --python-exit-code 1 \
    --python "$RUN_IN/tools/bl_pytest.py" -- "${PYTEST_ARGS[@]}" "$RUN_IN/tests" \
    --ignore="$RUN_IN/tests/test_cli.py"
fi
if want cli; then
  run_step "batch command (blender -c painanim)" 900 "${IN_ROOT[@]}" blender -b --python-exit-code 1 \
    --python "$RUN_IN/tools/bl_pytest.py" -- "${PYTEST_ARGS[@]}" "$RUN_IN/tests/test_cli.py"
fi
if want bench; then
  run_step "import + re-bake speed (blender -b)" 600 "${IN_ROOT[@]}" blender -b --python-exit-code 1 \
    --python "$RUN_IN/tools/bench_import.py"
fi
ui_rc=1
if want ui; then
  run_step "UI clicked on Xvfb" 600 "${IN_ROOT[@]}" python3 "$RUN_IN/tools/ui_driver.py" \
    --startup "$RUN_IN/tools/ui_startup.py" --exchange "$RUN_IN/ui-exchange" --shots "$RUN_IN/out/ui"
  [[ "${RESULTS[-1]}" == *PASS* ]] && ui_rc=0
fi
if want negative; then
  if [[ $ui_rc -eq 0 ]]; then
    # (a) A patched copy of the zip under test, bake_pain's execute raising, rebuilt by
    #     Blender's own extension builder and installed into a second HOME.
    t=$SECONDS
    rc=0
    mkdir -p "$RUN/broken-src" "$RUN/broken-dist" "$RUN/home-broken"
    root_cmd "$RUN_IN/home-broken"
    {
      "${ROOT_CMD[@]}" python3 -m zipfile -e "$RUN_IN/$(basename "$ZIP")" "$RUN_IN/broken-src" &&
        "${ROOT_CMD[@]}" python3 "$RUN_IN/tools/break_operator.py" "$RUN_IN/broken-src" painanim.bake_pain &&
        "${ROOT_CMD[@]}" blender --command extension build --source-dir "$RUN_IN/broken-src" \
          --output-dir "$RUN_IN/broken-dist" &&
        "${ROOT_CMD[@]}" blender --command extension install-file -r user_default -e \
          "$RUN_IN/broken-dist/$(basename "$ZIP")"
    } >"$RUN/out/broken-build.log" 2>&1 || rc=$?
    grep -q 'Installed "painanim"' "$RUN/out/broken-build.log" || { [[ $rc -ne 0 ]] || rc=1; }
    record "build + install a broken copy" "$rc" $((SECONDS - t))
    if [[ $rc -eq 0 ]]; then
      run_step "UI negative control (Bake raises)" 600 "${ROOT_CMD[@]}" python3 "$RUN_IN/tools/ui_driver.py" \
        --startup "$RUN_IN/tools/ui_startup.py" --exchange "$RUN_IN/ui-exchange-broken" \
        --shots "$RUN_IN/out/ui/broken" --expect-failure --bake-timeout 30
    else
      cat "$RUN/out/broken-build.log" >&2
    fi
    # (b) Bake "works" but does nothing (execute replaced in the running Blender): only the
    #     check of Blender's state after the click can catch this one.
    run_step "UI negative control (Bake no-op)" 600 "${IN_ROOT[@]}" python3 "$RUN_IN/tools/ui_driver.py" \
      --startup "$RUN_IN/tools/ui_startup.py" --exchange "$RUN_IN/ui-exchange-noop" \
      --shots "$RUN_IN/out/ui/broken-noop" --break-ops painanim.bake_pain:noop --expect-failure --bake-timeout 20
  else
    # Without a passing UI test the controls prove nothing; the run already fails.
    record "UI negative controls" 1 0
    log "negative controls not run: the UI test itself did not pass"
  fi
fi

# ---------------------------------------------------------------- 6. results
if [[ -d "$RUN/out/ui" ]]; then
  rm -rf "$OUT_UI"
  mkdir -p "$(dirname "$OUT_UI")"
  cp -r "$RUN/out/ui" "$OUT_UI"
  cp "$install_log" "$RUN/out/broken-build.log" "$OUT_UI/" 2>/dev/null || true
  log "screenshots and logs: $OUT_UI"
fi

echo
echo "Real Blender ($(grep -o 'Blender [0-9.]* *[A-Z]*' "$RUN/out/ui/blender.log" 2>/dev/null | head -n 1 || echo 'sid'), root $ROOT):"
printf '  %s\n' "${RESULTS[@]}"
echo "  total $((SECONDS - T_START)) s"
[[ $FAILED -eq 0 ]] || die "real-Blender tests failed"
echo "real-Blender tests passed"
