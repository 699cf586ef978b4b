"""A capture from an emulated bench in a process of its own, for the SIGKILL, SIGINT/SIGTERM and
file-size tests: `python capture_proc.py OUT record [FSIZE_BYTES]` or `python capture_proc.py OUT cli`.
Prints "capturing" once the devices are up."""

import resource
import socket
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run as a script: the repository root
from dummyarm.capture.record import CaptureConfig, record
from dummyarm.errors import DummyarmError

from tests.support.capture_helpers import LiftingArm, SessionWatch, emulated_bench


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fill_up(out: Path, more_bytes: int) -> None:
    """Once the session has flushed 50 joint states, let it write `more_bytes` more, then fail
    with EFBIG, as on a full disk. Printed: the size the file may reach."""
    watch = SessionWatch(out)
    counted = watch.wait(lambda c: c.get("dummy_samples", 0) >= 50, "50 joint states")
    # the next meta.json comes after a flush of everything the last one counted
    watch.wait(lambda c: c.get("dummy_samples", 0) > counted["dummy_samples"], "a second meta.json")
    limit = (out / "session.mcap").stat().st_size + more_bytes
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    print(f"limit {limit} {counted['dummy_samples']}", flush=True)


def main() -> int:
    out, mode = sys.argv[1], sys.argv[2]
    if mode == "record":
        with emulated_bench("fri") as bench:
            if len(sys.argv) > 3:
                threading.Thread(target=fill_up, args=(Path(out), int(sys.argv[3])), daemon=True).start()
            print("capturing", flush=True)
            try:
                record(bench.dummy, bench.robot, out, CaptureConfig(write_rrd=False))
            except DummyarmError as e:
                print(e, file=sys.stderr)
                return 3
        return 0
    from dummyarm.cli import main as cli
    from dummyarm.dummy.emulated_port import EmulatedDummy
    from dummyarm.dummy.emulator import DummyDevice, still
    from dummyarm.robot.fri.emulator import EmulatedFriController

    port = free_udp_port()
    with EmulatedDummy(DummyDevice(still([500.0] * 6))) as emu:
        controller = EmulatedFriController(LiftingArm(2), client=("127.0.0.1", port), send_period_ms=2)
        controller.open_session()
        controller.start()
        print("capturing", flush=True)
        try:
            return cli(["capture", "--serial", emu.port, "--fri", f"127.0.0.1:{port}", "--out", out])
        finally:
            controller.close()


if __name__ == "__main__":
    sys.exit(main())
