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

# All in one function, so bash has read the whole script before it runs any of it (the check runs
# for many minutes, and the file may change meanwhile).
main() {
    local keep_packages=0 keep_clone=0 ref=HEAD arg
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
    keep=$keep_clone
    trap '[ "$keep" -eq 1 ] || rm -rf "$work"' EXIT
    [ -z "$(git -C "$repo" status --porcelain --untracked-files=no)" ] ||
        echo "fresh-machine-check: note: $repo has uncommitted changes; the clone has $ref only"

    if [ "$keep_packages" -eq 1 ]; then
        record removal "skipped (--keep-packages)"
    else
        remove_packages || { summary; exit 1; }
    fi

    git clone -q "$repo" "$work/dummyarm"
    git -C "$work/dummyarm" checkout -q "$commit"
    cd "$work/dummyarm"
    export CI=true  # as .ci/run: a test that would skip for want of a package fails instead
    local status=0
    step "make test" make test || status=1
    step "make demo" make demo || status=1
    [ ! -f build/demo/table1.md ] || { echo "-- build/demo/table1.md:"; cat build/demo/table1.md; }
    [ "$status" -eq 0 ] || keep=1
    summary
    exit "$status"
}

results=()
record() { results+=("$(printf '%-10s %s' "$1" "$2")"); }

summary() {
    echo
    echo "fresh-machine-check: commit ${commit:0:12}; logs in $work$([ "$keep" -eq 1 ] || echo ' (removed)')"
    printf '  %s\n' "${results[@]}"
}

remove_packages() {  # remove what deps.sh installs, except git (the check clones with it)
    local pkgs p installed=() still
    mapfile -t pkgs < <("$repo/tools/deps.sh" --list | grep -vx git)
    [ "$(id -u)" -eq 0 ] || { echo "fresh-machine-check: removing packages needs root" >&2; exit 2; }
    for p in "${pkgs[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" && installed+=("$p")
    done
    if [ ${#installed[@]} -gt 0 ]; then
        # --auto-remove also takes the dependencies only they pulled in (simavr's libraries,
        # binutils-avr, python3.11-venv), as on a machine that never had them.
        echo "== apt-get remove --auto-remove ${installed[*]}"
        echo "   removes:" $(apt-get -s remove --auto-remove "${installed[@]}" | awk '/^Remv/ {print $2}')
        DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 remove --auto-remove -y -qq \
            "${installed[@]}" >/dev/null
    fi
    still=$(dpkg-query -W -f='${Status}\n' "${pkgs[@]}" 2>/dev/null | grep -c ' installed$' || true)
    if [ "$still" -ne 0 ]; then
        record removal "FAIL ($still of ${#pkgs[@]} packages still installed)"
        return 1
    fi
    record removal "done (${#installed[@]} packages were installed)"
}

step() {  # step NAME COMMAND...: run it once, log to $work, record pass/fail, time, test counts
    local name="$1" log="$work/${1// /-}.log" start rc verdict counts
    shift
    echo "== $name (log: $log)"
    start=$(date +%s)
    set +e
    "$@" >"$log" 2>&1
    rc=$?
    set -e
    verdict=$([ "$rc" -eq 0 ] && echo pass || echo "FAIL (exit $rc)")
    # pytest's closing line ("480 passed, 1 skipped in 300.1s"), not the native tests' one
    counts=$(grep -E '[0-9]+ (passed|failed).* in [0-9.]+s' "$log" | tail -1 | tr -d '=')
    record "$name" "$(printf '%-16s %5d s  %s' "$verdict" $(($(date +%s) - start)) "$counts")"
    [ "$rc" -eq 0 ] || { echo "-- last lines of $log:"; tail -25 "$log"; }
    return "$rc"
}

main "$@"
