#!/usr/bin/env bash
# The README's two commands on a fresh machine, each run once: remove the Debian packages that
# tools/deps.sh installs, clone this repository into a temporary folder, run `make test` and then
# `make demo` there, and print a summary. It restores nothing itself: `make test` reinstalls the
# packages, as it would for a new user.
#
#   tools/fresh-machine-check.sh [--keep-packages] [--keep-clone] [REF]
#
# REF (default HEAD) is the commit to clone: commit your changes first. --keep-packages skips the
# removal (a dry run of the clone and the two commands); --keep-clone keeps the temporary folder,
# which is also kept when a step fails. Run as root on Debian 12; it exits non-zero when a step
# fails. git stays installed: the check needs it to clone. Both commands run with CI=true, as
# .ci/run does, so a test that would skip for want of a package fails instead.
set -euo pipefail

keep_packages=0 keep_clone=0 ref=HEAD
for arg in "$@"; do
    case "$arg" in
        --keep-packages) keep_packages=1 ;;
        --keep-clone) keep_clone=1 ;;
        -h | --help) sed -n '2,/^set /p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; exit 0 ;;
        -*) echo "fresh-machine-check: unknown option $arg" >&2; exit 2 ;;
        *) ref="$arg" ;;
    esac
done

repo="$(cd "$(dirname "$0")/.." && pwd)"
commit="$(git -C "$repo" rev-parse --verify "$ref^{commit}")"
work="$(mktemp -d /tmp/dummyarm-fresh.XXXXXX)"
status=0
cleanup() { [ "$keep_clone" -eq 1 ] || [ "$status" -ne 0 ] || rm -rf "$work"; }
trap cleanup EXIT
results=()
[ -z "$(git -C "$repo" status --porcelain --untracked-files=no)" ] ||
    echo "fresh-machine-check: note: $repo has uncommitted changes; the clone has ${ref} only"

step() {  # step NAME LOG COMMAND...: run one step, log to a file, time it, record the result
    local name="$1" log="$2" start rc
    shift 2
    echo "== $name (log: $log)"
    start=$(date +%s)
    set +e
    "$@" >"$log" 2>&1
    rc=$?
    set -e
    results+=("$(printf '%-10s %-16s %4d s  %s' "$name" "$([ $rc -eq 0 ] && echo pass || echo "FAIL (exit $rc)")" \
        $(($(date +%s) - start)) "$(grep -E '^=*.*[0-9]+ (passed|failed)' "$log" | tail -1 | tr -d '=')")")
    [ $rc -eq 0 ] || { echo "-- last lines of $log:"; tail -25 "$log"; }
    return $rc
}

summary() {
    echo
    echo "fresh-machine-check: commit ${commit:0:12}, clone and logs in $work$(
        [ "$keep_clone" -eq 1 ] || [ "$status" -ne 0 ] || echo ' (removed)')"
    printf '  %s\n' "${results[@]}"
}

mapfile -t pkgs < <("$repo/tools/deps.sh" --list | grep -vx git)
if [ "$keep_packages" -eq 0 ]; then
    [ "$(id -u)" -eq 0 ] || { echo "fresh-machine-check: the package removal needs root" >&2; exit 2; }
    installed=()
    for p in "${pkgs[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" && installed+=("$p")
    done
    if [ ${#installed[@]} -gt 0 ]; then
        # --auto-remove also takes the dependencies they alone pulled in (simavr's libraries,
        # binutils-avr, python3.11-venv), as on a machine that never had them.
        echo "== apt-get remove --auto-remove ${installed[*]}"
        echo "   removes: $(apt-get -s remove --auto-remove "${installed[@]}" | awk '/^Remv/ {printf "%s ", $2}')"
        DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 remove --auto-remove -y -qq \
            "${installed[@]}" >/dev/null
    fi
    still=$(dpkg-query -W -f='${Package} ${Status}\n' "${pkgs[@]}" 2>/dev/null | grep -c ' installed$' || true)
    results+=("$(printf '%-10s %s' removal "$([ "$still" -eq 0 ] && echo "done (${#installed[@]} packages)" \
        || echo "FAIL ($still still installed)")")")
    [ "$still" -eq 0 ] || { status=1; summary; exit 1; }
else
    results+=("$(printf '%-10s %s' removal 'skipped (--keep-packages)')")
fi

git clone -q "$repo" "$work/dummyarm"
git -C "$work/dummyarm" checkout -q "$commit"
cd "$work/dummyarm"
export CI=true
step "make test" "$work/make-test.log" make test || status=1
step "make demo" "$work/make-demo.log" make demo || status=1
if [ -f build/demo/table1.md ]; then
    echo "-- build/demo/table1.md:"
    cat build/demo/table1.md
fi
summary
exit $status
