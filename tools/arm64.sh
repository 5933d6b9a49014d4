#!/usr/bin/env bash
# make test-arm64: the notebooks' checked outputs and the exercises' reference solutions on
# ARM64, under Debian's arm64 Python 3.11 run by qemu-user (README.md, "The tests").
#
#   1. binfmt_misc mounted if it is not, and qemu-aarch64 registered from qemu-user-static's
#      /usr/lib/binfmt.d/qemu-aarch64.conf if it is not: the kernel then runs arm64 programs;
#   2. a Debian bookworm arm64 root file system (debootstrap, from the mirror apt uses) in
#      $LABKIT_ARM64_CACHE (default /var/cache/labkit-arm64), built once and kept;
#   3. in it a venv, /opt/labkit, with environment.txt's pins from aarch64 wheels (downloaded
#      by this machine's pip, LABKIT_HOST_PYTHON, for the chroot's Python and glibc), made again
#      when environment.txt changes;
#   4. the project bind-mounted read-only at /labkit, and in the chroot one pytest run: nbval
#      with the Makefile's options over the notebooks below, and tests/reference_solutions.py
#      (every exercise's reference solution graded by `labkit grade` to full marks).
#
# Steps 2–4 run in a mount namespace and a PID namespace of their own (unshare): when the run
# ends, however it ends, the kernel drops its mounts and kills whatever it left in the chroot
# (the EXIT trap unmounts them first). Needs root; LABKIT_SKIP_ARM64=1 skips it, saying so.
# LABKIT_ARM64_TESTS="notebooks/07_nonlinear_pid.ipynb …" runs those pytest arguments instead.
# A failure names its step and exits non-zero.
set -euo pipefail

SUITE=bookworm                    # Debian 12: Python 3.11, the project's Python
INCLUDE=python3-venv,ca-certificates
ROOTFS_STAMP="suite=$SUITE include=$INCLUDE v1"   # a change here builds the root file system anew
# Notebook 09 is left out: none of its outputs is checked (every cell is NBVAL_IGNORE_OUTPUT)
# and it drives the virtual rig in real time, which on a CPU emulated ten times slower tests
# qemu's speed, not ARM64's numbers. Every other notebook has checked outputs.
cd "$(dirname "$0")/.."
project=$(pwd)
NOTEBOOKS=(notebooks/0[1-8]*.ipynb notebooks/10_*.ipynb)
CPU_SCALE=10                      # the grader's CPU limits x10 under qemu (tests/reference_solutions.py)
cache=${LABKIT_ARM64_CACHE:-/var/cache/labkit-arm64}
root=$cache/root
step="start"

fail() { echo "test-arm64: FAILED at $step: $*" >&2; exit 1; }
say() { echo "test-arm64: $*"; }
since() { echo "$(( $(date +%s) - $1 )) s"; }

# The whole file is read before anything runs (functions, called at its end): a run is not
# disturbed by an edit of this file while it runs.

# ==================================================================== outside: checks, binfmt
outside() {  # then this file again (inside) as PID 1 of new PID and mount namespaces
  if [ -n "${LABKIT_SKIP_ARM64:-}" ]; then
    say "SKIPPED: LABKIT_SKIP_ARM64 is set (nothing ran on ARM64)"
    exit 0
  fi
  step="checking the machine"
  [ "$(id -u)" = 0 ] || fail "needs root (debootstrap, chroot, mount, binfmt_misc): run it" \
      "as root, or set LABKIT_SKIP_ARM64=1 to skip it by name"
  host_python=${LABKIT_HOST_PYTHON:-python3}     # make test-arm64: the project's .venv
  "$host_python" -m pip --version >/dev/null 2>&1 || fail "$host_python has no pip (it downloads" \
      "the aarch64 wheels; LABKIT_HOST_PYTHON names another Python)"
  for tool in debootstrap qemu-aarch64-static unshare chroot; do
    command -v "$tool" >/dev/null || fail "no $tool here: apt-get install debootstrap" \
        "qemu-user-static (.ci/run does), or set LABKIT_SKIP_ARM64=1 to skip it by name"
  done
  start=$(date +%s)
  step="registering qemu-aarch64 with binfmt_misc"
  binfmt=/proc/sys/fs/binfmt_misc
  if [ ! -e "$binfmt/register" ]; then
    mount -t binfmt_misc binfmt_misc "$binfmt" || fail "cannot mount binfmt_misc on $binfmt:" \
        "without it this machine cannot run arm64 programs (LABKIT_SKIP_ARM64=1 skips this by name)"
  fi
  if [ ! -e "$binfmt/qemu-aarch64" ]; then
    conf=/usr/lib/binfmt.d/qemu-aarch64.conf
    [ -f "$conf" ] || fail "no $conf (Debian's qemu-user-static has it)"
    grep -v '^#' "$conf" > "$binfmt/register" || fail "the kernel refused $conf"
  fi
  grep -qx enabled "$binfmt/qemu-aarch64" || fail "$binfmt/qemu-aarch64 is disabled"
  # Without the F flag the kernel looks for the interpreter inside the chroot: copied there.
  grep -q '^flags:.*F' "$binfmt/qemu-aarch64" \
    && interpreter="" || interpreter=$(awk '$1 == "interpreter" {print $2}' "$binfmt/qemu-aarch64")
  set +e
  LABKIT_ARM64_CACHE=$cache LABKIT_ARM64_INTERPRETER=$interpreter LABKIT_HOST_PYTHON=$host_python \
    unshare --pid --fork --kill-child --mount --propagation private bash "$project/tools/arm64.sh" --inside
  status=$?
  set -e
  say "took $(since "$start") in all"
  [ "$status" = 0 ] || { echo "test-arm64: FAILED (status $status; the step is named above)" >&2
                         exit "$status"; }
  say "passed"
  exit 0
}

inside() {

  # ================================================================ inside: PID 1 of its namespaces
  trap 'exit 130' INT TERM
  host_python=$LABKIT_HOST_PYTHON
  mounts=()
  unmount() {
    local i
    for (( i=${#mounts[@]}-1; i>=0; i-- )); do umount "${mounts[i]}" 2>/dev/null || umount -l "${mounts[i]}"; done
  }
  trap unmount EXIT
  mnt() { mount "$@"; mounts+=("${!#}"); }   # mount, remembering the mount point (last argument)

  in_root() {  # a command in the chroot, with a clean environment (no OPENBLAS_CORETYPE of x86's)
    chroot "$root" /usr/bin/env -i HOME=/root PATH=/opt/labkit/bin:/usr/bin:/bin LANG=C.UTF-8 "$@"
  }

  # ---------------------------------------------------------------- the root file system
  step="building the arm64 root file system"
  if [ -f "$root/.labkit-rootfs" ] && [ "$(cat "$root/.labkit-rootfs")" = "$ROOTFS_STAMP" ]; then
    say "reusing the arm64 root file system in $root"
  else
    mirror=$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null \
             || true)
    [ -n "$mirror" ] || mirror=$(awk '/^deb / {print $2; exit}' /etc/apt/sources.list \
                                 2>/dev/null || true)
    mirror=${mirror:-http://deb.debian.org/debian}
    say "building a Debian $SUITE arm64 root file system in $root from $mirror (about 8 min)"
    start=$(date +%s)
    mkdir -p "$cache"
    rm -rf "$root" "$cache/root.new"
    log=$cache/debootstrap.log
    debootstrap --arch=arm64 --variant=minbase --include="$INCLUDE" "$SUITE" "$cache/root.new" \
      "$mirror" > "$log" 2>&1 || { tail -20 "$log" >&2; fail "debootstrap failed (log: $log)"; }
    echo "$ROOTFS_STAMP" > "$cache/root.new/.labkit-rootfs"
    mv "$cache/root.new" "$root"
    say "root file system built in $(since "$start")"
  fi
  if [ -n "${LABKIT_ARM64_INTERPRETER:-}" ]; then
    mkdir -p "$root$(dirname "$LABKIT_ARM64_INTERPRETER")"
    cp -L "$LABKIT_ARM64_INTERPRETER" "$root$LABKIT_ARM64_INTERPRETER"
  fi

  step="mounting /proc, /dev, /tmp and the project in the chroot"
  mount --make-rprivate /
  mnt -t proc proc "$root/proc"
  mnt --bind /dev "$root/dev"
  mnt -t devpts -o newinstance,ptmxmode=0666 devpts "$root/dev/pts"
  mnt --bind "$root/dev/pts/ptmx" "$root/dev/ptmx"
  mnt -t tmpfs -o mode=1777 shm "$root/dev/shm"
  mnt -t tmpfs -o mode=1777 tmp "$root/tmp"
  mkdir -p "$root/labkit"
  mnt --bind "$project" "$root/labkit"
  mount -o remount,bind,ro "$root/labkit"
  in_root /bin/true || fail "cannot run an arm64 program in $root (binfmt: qemu-aarch64)"

  # ---------------------------------------------------------------- the venv
  step="installing environment.txt in the arm64 venv"
  env_stamp="$(sha256sum < "$project/environment.txt" | cut -d' ' -f1) $(in_root python3 -V)"
  if [ -f "$root/opt/labkit/.labkit-env" ] && [ "$(cat "$root/opt/labkit/.labkit-env")" = "$env_stamp" ]
  then
    say "reusing the arm64 venv /opt/labkit (environment.txt unchanged)"
  else
    say "installing environment.txt into the arm64 venv /opt/labkit"
    start=$(date +%s)
    # pip resolves and downloads natively (pip in the chroot took 18 min under qemu for what
    # takes 30 s here), with the tags the chroot's glibc accepts, through this machine's pip
    # configuration; pip in the chroot then installs from that folder alone, without the
    # network (and without compiling: compileall does that below, on both cores).
    glibc=$(in_root python3 -c 'import os; print(os.confstr("CS_GNU_LIBC_VERSION").split()[1])')
    python=$(in_root python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    tags=()
    for (( minor=${glibc#2.}; minor>=17; minor-- )); do tags+=(--platform "manylinux_2_${minor}_aarch64"); done
    wheels=/var/cache/labkit-wheels
    rm -rf "$root/opt/labkit" "$root$wheels"
    "$host_python" -m pip download --quiet --only-binary=:all: --python-version "$python" \
        --implementation cp "${tags[@]}" --platform manylinux2014_aarch64 -d "$root$wheels" \
        -r "$project/environment.txt" \
      || fail "pip ($host_python) could not download environment.txt's aarch64 wheels (its output is above)"
    cp "$project/environment.txt" "$root$wheels/environment.txt"
    in_root python3 -m venv /opt/labkit || fail "python3 -m venv failed in the chroot"
    in_root python -m pip install --quiet --no-index --find-links "$wheels" --only-binary=:all: \
        --no-compile -r "$wheels/environment.txt" \
      || fail "pip in the chroot could not install environment.txt from the wheels (output above)"
    rm -rf "$root$wheels"
    # Compiled once here, two at a time: the grader's runs do not write bytecode, and without
    # it each graded notebook compiles numpy, scipy, pandas … again (grading 237 → 478 s).
    site=$(in_root python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    in_root python -m compileall -q -j 2 -x '/tests?/' "$site" > /dev/null \
      || fail "compileall failed in the chroot's venv"
    # labkit itself from the bind-mounted project, as an editable install would be.
    echo /labkit > "$root$site/labkit-project.pth"
    echo "$env_stamp" > "$root/opt/labkit/.labkit-env"
    say "venv installed in $(since "$start")"
  fi

  # ---------------------------------------------------------------- the run
  step="pytest in the arm64 chroot"
  # the grading first among the files conftest.py does not rank (its long tail ends sooner)
  tests=(tests/reference_solutions.py "${NOTEBOOKS[@]}")
  [ -z "${LABKIT_ARM64_TESTS:-}" ] || read -ra tests <<< "$LABKIT_ARM64_TESTS"
  # qemu-user refuses new user namespaces (unshare: EINVAL), so bubblewrap cannot run here:
  # the grader uses its fallback sandbox (nobody + rlimits; qemu passes RLIMIT_CPU on, not
  # RLIMIT_AS). The checks and their grading are the same.
  say "$(in_root python -c 'import platform, sys, numpy; from labkit.grading import sandbox
print(platform.machine(), "Python", sys.version.split()[0], "numpy", numpy.__version__,
      "- the grader'"'"'s sandbox:", sandbox.protection_available())')"
  start=$(date +%s)
  set +e
  in_root OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MPLBACKEND=Agg LABKIT_SOURCE= LABKIT_EMPS= \
    PYTHONPYCACHEPREFIX=/var/cache/labkit-pycache LABKIT_CPU_SCALE=$CPU_SCALE \
    sh -c 'cd /labkit && exec python -m pytest -p no:cacheprovider -p no:hypothesispytest -n 2 --dist loadfile \
             --no-loadscope-reorder --nbval-lax --nbval-current-env \
             --nbval-sanitize-with tests/nbval_sanitize.cfg --fork-kernels --durations=10 -vv "$@"' \
    pytest "${tests[@]}"
  status=$?
  set -e
  say "pytest in the chroot took $(since "$start")"
  [ "$status" = 0 ] || fail "pytest exited with status $status (its failures are listed above)"
}

if [ "${1:-}" = "--inside" ]; then inside; else outside; fi
