#!/usr/bin/env bash
# Install the Debian 12 packages that build and test dummyarm, when any is missing.
# Without apt (or without root) it prints the exact command instead and fails: a missing
# package is never a skip. `tools/deps.sh --list` prints the package names, one a line
# (tools/fresh-machine-check.sh removes them to try a first run).
set -euo pipefail

# One package a line, with what needs it; add new ones here.
PKGS=(
    gcc-avr            # avr-gcc 5.4: the firmware
    avr-libc           # the AVR C library and headers
    arduino-core-avr   # the Arduino core and the Mega's pin variant
    simavr             # the ATmega2560 emulator ...
    libsimavr-dev      # ... and its library and headers, for the harness (firmware/sim)
    libelf-dev         # the harness loads ELF files
    pkg-config         # simavr's compiler flags
    clang              # the harness, native tests and libFuzzer (pulls in libc6-dev)
    libclang-rt-14-dev # clang's sanitizer and fuzzer runtimes
    clang-format       # make lint
    socat              # pty pairs: the twin's slcan CAN path
    python3-venv       # python3 and the .venv
    git                # the firmware's build id; cloning
    prusa-slicer       # the printed parts' masses checked against a real slicer (tests/hardware)
    chromium           # headless, software GL: the served rerun web viewer renders (tests/view)
)

if [ "${1:-}" = "--list" ]; then
    printf '%s\n' "${PKGS[@]}"
    exit 0
fi

missing=()
for p in "${PKGS[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if command -v apt-get >/dev/null && [ "$(id -u)" -eq 0 ]; then
    echo "deps: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    # Wait for another apt run (an unattended upgrade) rather than fail on its lock.
    apt-get -o DPkg::Lock::Timeout=600 update -qq
    $cmd -o DPkg::Lock::Timeout=600 -qq >/dev/null
    exit 0
fi
echo "deps: missing Debian packages: ${missing[*]}" >&2
echo "deps: install them with:  sudo $cmd" >&2
exit 1
