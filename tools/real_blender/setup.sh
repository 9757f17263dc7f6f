#!/usr/bin/env bash
# Build (once) the Debian sid root that runs the real Blender 5.2 LTS for `make test-blender`.
#
# Why a sid root: the PyPI bpy module has no UI, no `blender -c` and stops at 5.0.1; Debian
# unstable carries Blender 5.2.2 LTS.  Recipe and pitfalls: ../shared/docs/real-blender.md.
#
# The root lives in <repo>/.cache/sid-blender (git ignores .cache/), or $PAINANIM_SID_ROOT.
# A stamp file written last marks a complete root; a root without it (an interrupted build)
# is removed and rebuilt.  The stamp records the package list, so changing the list below
# rebuilds too.  Any failure exits non-zero with the reason: this never "passes" by skipping.
#
# Usage: tools/real_blender/setup.sh [--force]      (must run as root: debootstrap, chroot, mount)
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=common.sh
. "$HERE/common.sh"

FORCE=0
[[ "${1:-}" == "--force" ]] && FORCE=1

MIRROR="${PAINANIM_SID_MIRROR:-http://deb.debian.org/debian}"
# No versions pinned: sid moves, and a vanished package must fail the set-up loudly.
# python3-cattr/-requests/-zstandard: without them Blender's own extension add-on (bl_pkg)
# fails to register and `blender --command extension` does not exist.
# Mesa gives the UI software OpenGL on Xvfb.
PACKAGES=(
  blender python3-numpy python3-pytest
  python3-cattr python3-requests python3-zstandard
  libgl1-mesa-dri libegl-mesa0 libglx-mesa0
  xvfb xauth xdotool x11-apps x11-utils imagemagick
  fonts-dejavu-core
)
STAMP_TEXT="painanim sid root v1: ${PACKAGES[*]}"

[[ $EUID -eq 0 ]] || die "setup needs root (debootstrap, chroot and mount); run it as root"

if [[ $FORCE -eq 0 && -f "$STAMP" && "$(cat "$STAMP")" == "$STAMP_TEXT" ]]; then
  log "sid root ready: $ROOT"
  exit 0
fi

mkdir -p "$(dirname "$ROOT")"
exec 8>"$ROOT.lock"
flock -w 3600 8 || die "timed out waiting for another set-up/run holding $ROOT.lock"
# Another process may have finished the root while we waited for the lock.
if [[ $FORCE -eq 0 && -f "$STAMP" && "$(cat "$STAMP")" == "$STAMP_TEXT" ]]; then
  log "sid root ready: $ROOT"
  exit 0
fi

T0=$SECONDS
if [[ -e "$ROOT" ]]; then
  log "removing incomplete or outdated root $ROOT"
  remove_root
fi

if ! command -v debootstrap >/dev/null 2>&1; then
  command -v apt-get >/dev/null 2>&1 ||
    die "debootstrap is not installed and there is no apt-get to install it"
  log "installing debootstrap on the host"
  timeout 600 apt-get update -q >/dev/null || die "apt-get update failed on the host (no network to the Debian mirror?)"
  DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -q debootstrap >/dev/null ||
    die "apt-get install debootstrap failed on the host"
fi

mkdir -p "$ROOT"
log "debootstrap sid into $ROOT (mirror $MIRROR)"
timeout 1500 debootstrap --variant=minbase --include=ca-certificates sid "$ROOT" "$MIRROR" \
  >"$ROOT.debootstrap.log" 2>&1 ||
  die "debootstrap of sid failed; last lines of $ROOT.debootstrap.log:
$(tail -n 15 "$ROOT.debootstrap.log")"

trap 'unmount_root' EXIT
mount_root

APT=(apt-get -o Acquire::Check-Valid-Until=false -o Acquire::Retries=3)
log "apt-get update in the root"
# Check-Valid-Until=false: the mirror's sid Release can look "expired" against this clock.
timeout 600 chroot "$ROOT" "${APT[@]}" update -q >"$ROOT.apt.log" 2>&1 ||
  die "apt-get update inside the sid root failed:
$(tail -n 15 "$ROOT.apt.log")"
log "apt-get install ${PACKAGES[*]}"
timeout 2400 chroot "$ROOT" env DEBIAN_FRONTEND=noninteractive "${APT[@]}" install -y -q \
  --no-install-recommends "${PACKAGES[@]}" >>"$ROOT.apt.log" 2>&1 ||
  die "apt-get install inside the sid root failed (a sid package missing or broken?):
$(grep -E '^(E:|W:)|Unable|unmet|Depends' "$ROOT.apt.log" | tail -n 15)"
chroot "$ROOT" apt-get clean

log "checking the root"
for tool in blender Xvfb xdotool xwd xwininfo convert python3; do
  chroot "$ROOT" sh -c "command -v $tool" >/dev/null || die "$tool missing from the sid root"
done
mkdir -p "$ROOT/tmp/painanim-setup-home"
probe="$(chroot "$ROOT" env HOME=/tmp/painanim-setup-home blender -b --factory-startup \
  --python-exit-code 1 --python-expr \
  'import bpy, sys, numpy, pytest; print("PROBE", bpy.app.version_string, sys.version.split()[0], numpy.__version__, pytest.__version__)' \
  2>&1)" || die "Blender does not start in the sid root:
$probe"
rm -rf "$ROOT/tmp/painanim-setup-home"
line="$(grep '^PROBE' <<<"$probe")" || die "Blender started but the probe printed nothing:
$probe"
log "Blender/Python/numpy/pytest: ${line#PROBE }"
grep -q 'bl_pkg\|Traceback' <<<"$probe" && die "Blender printed errors at start (bl_pkg not registered?):
$probe"

unmount_root
trap - EXIT
printf '%s' "$STAMP_TEXT" >"$STAMP"
log "sid root complete in $((SECONDS - T0)) s: $(du -sh --one-file-system "$ROOT" | cut -f1)"
