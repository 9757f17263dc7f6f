# Shared shell helpers for tools/real_blender/setup.sh and run.sh (sourced, not run).
#
# Paths are computed from this file's place in the repo, so a clone in any folder works.
# The mount helpers only touch mounts under $ROOT, and remove_root refuses to delete a
# root that still has anything mounted in it (a bind-mounted /dev would be wiped otherwise).

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
ROOT="${PAINANIM_SID_ROOT:-$REPO/.cache/sid-blender}"
ROOT="$(realpath -m "$ROOT")"
STAMP="$ROOT/.painanim-root-complete"

log() { printf '[real-blender %(%H:%M:%S)T] %s\n' -1 "$*" >&2; }
die() {
  printf '[real-blender] FAILED: %s\n' "$*" >&2
  exit 1
}

case "$ROOT" in
  / | /bin* | /boot* | /dev* | /etc* | /lib* | /proc* | /sys* | /usr* | /var*)
    die "refusing to use $ROOT as the sid root" ;;
esac

# Mount points under $ROOT, deepest first.
mounts_under_root() {
  awk -v r="$ROOT" '$2 == r || index($2, r "/") == 1 { print $2 }' /proc/self/mounts | sort -r
}

mount_root() {
  local d
  # Blender warns "Could not get a list of mounted file-systems" without /etc/mtab.
  [[ -e "$ROOT/etc/mtab" || -L "$ROOT/etc/mtab" ]] || ln -s ../proc/self/mounts "$ROOT/etc/mtab"
  for d in proc dev; do
    mkdir -p "$ROOT/$d"
    mountpoint -q "$ROOT/$d" && continue
    mount --bind "/$d" "$ROOT/$d" || die "mount --bind /$d $ROOT/$d failed"
  done
  # /dev/shm is a separate mount on the host; give the root its own small tmpfs.
  if [[ -d "$ROOT/dev/shm" ]] && ! mountpoint -q "$ROOT/dev/shm"; then
    mount -t tmpfs -o size=256m,mode=1777 painanim-shm "$ROOT/dev/shm" ||
      die "mounting a tmpfs on $ROOT/dev/shm failed"
  fi
}

# Unmount everything under $ROOT; called from EXIT traps, so it must not exit early.
unmount_root() {
  local m tries
  for tries in 1 2 3 4 5; do
    [[ -z "$(mounts_under_root)" ]] && return 0
    while read -r m; do
      [[ -n "$m" ]] && umount "$m" 2>/dev/null
    done < <(mounts_under_root)
    [[ -z "$(mounts_under_root)" ]] && return 0
    sleep 1
  done
  # Still busy (a straggler process): detach lazily so nothing stays bound to the host.
  while read -r m; do
    [[ -n "$m" ]] && umount -l "$m" 2>/dev/null
  done < <(mounts_under_root)
  if [[ -n "$(mounts_under_root)" ]]; then
    printf '[real-blender] WARNING: still mounted under %s:\n%s\n' "$ROOT" "$(mounts_under_root)" >&2
    return 1
  fi
  return 0
}

remove_root() {
  unmount_root || die "cannot unmount everything under $ROOT; not deleting it"
  [[ -z "$(mounts_under_root)" ]] || die "something is still mounted under $ROOT; not deleting it"
  rm -rf --one-file-system "$ROOT"
  rm -f "$ROOT.debootstrap.log" "$ROOT.apt.log"
}
