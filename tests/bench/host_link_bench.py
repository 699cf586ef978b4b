"""Decode throughput of dummyarm.dummy.protocol.Deframer against a naive byte-at-a-time decoder.

Both decode the same stream of SAMPLE frames (1 in 100 corrupted) fed in chunks the size a
serial port hands over (64 B: one USB full-speed packet; 4096 B: a backlog). The naive baseline
is the obvious first version: a loop over every byte, COBS decoded in Python, the same CRC and
unpacking. "headroom" is frames/s divided by the dummy's top rate, 1000 frames/s. `--quick`:
2000 frames, one round (the suite's smallest size).
"""

from __future__ import annotations

import binascii
import struct
import sys
import time

from dummyarm.dummy import protocol as p

QUICK = "--quick" in sys.argv[1:]
N_FRAMES = 2_000 if QUICK else 20_000
TOP_RATE_HZ = 1000


def stream() -> bytes:
    frames = []
    for k in range(N_FRAMES):
        wire = bytearray(p.encode(p.Sample(k * 1000, (k % 1024, 83, 176, 537, 180, 335), 10, 0), k))
        if k % 100 == 99:  # flip a bit, never into a 0x00 (that would split the frame in two)
            wire[8] ^= 0x04 if wire[8] != 0x04 else 0x08
        frames.append(bytes(wire))
    return b"".join(frames)


def naive_cobs_decode(data: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data) + (1 if i + code == len(data) else 0):
            raise ValueError("bad COBS")
        out += data[i + 1 : i + code]
        i += code
        if code < 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


class NaiveDecoder:
    """Byte-at-a-time: append until 0x00, then decode the frame."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.good = 0
        self.bad = 0

    def feed(self, chunk: bytes) -> None:
        for b in chunk:
            if b:
                self.buf.append(b)
                continue
            try:
                raw = naive_cobs_decode(bytes(self.buf))
                body = raw[:-2]
                if binascii.crc_hqx(body, 0xFFFF) != struct.unpack("<H", raw[-2:])[0]:
                    raise ValueError("CRC")
                v = struct.unpack_from("<BBHI6HBB", body)
                p.Sample(v[3], v[4:10], v[10], v[11])  # the same typed value the Deframer gives
                self.good += 1
            except (ValueError, struct.error):
                self.bad += 1
            self.buf.clear()


def run_deframer(data: bytes, chunk: int) -> tuple[float, int, int]:
    d = p.Deframer()
    good = bad = 0
    t0 = time.perf_counter()
    for i in range(0, len(data), chunk):
        for item in d.feed(data[i : i + chunk]):
            if isinstance(item, p.Accepted):
                good += 1
            else:
                bad += 1
    return time.perf_counter() - t0, good, bad


def run_naive(data: bytes, chunk: int) -> tuple[float, int, int]:
    d = NaiveDecoder()
    t0 = time.perf_counter()
    for i in range(0, len(data), chunk):
        d.feed(data[i : i + chunk])
    return time.perf_counter() - t0, d.good, d.bad


def main() -> None:
    data = stream()
    print(__doc__.strip().splitlines()[0])
    print(f"{N_FRAMES} frames, {len(data) / 1e6:.2f} MB\n")
    header = (
        f"{'chunk B':>8}  {'decoder':<10}{'frames/s':>12}{'MB/s':>9}{'us/frame':>10}{'headroom':>10}"
        f"  {'speed-up':>8}"
    )
    print(header)
    print("-" * len(header))
    for chunk in (64, 4096):
        # Alternate the two, best of five each: a shared machine's load then hits both alike.
        results = {"Deframer": float("inf"), "naive": float("inf")}
        for _ in range(1 if QUICK else 5):
            for name, fn in (("Deframer", run_deframer), ("naive", run_naive)):
                seconds, good, bad = fn(data, chunk)
                if (good, bad) != (N_FRAMES - N_FRAMES // 100, N_FRAMES // 100):
                    raise SystemExit(f"{name} decoded {good} good / {bad} bad frames: wrong")
                results[name] = min(results[name], seconds)
        for name, seconds in results.items():
            fps = N_FRAMES / seconds
            ratio = results["naive"] / seconds
            print(
                f"{chunk:>8}  {name:<10}{fps:>12,.0f}{len(data) / seconds / 1e6:>9.2f}"
                f"{seconds / N_FRAMES * 1e6:>10.2f}{fps / TOP_RATE_HZ:>9.0f}x  {ratio:>7.1f}x"
            )


if __name__ == "__main__":
    main()
