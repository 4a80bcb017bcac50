#!/usr/bin/env python3
"""The host side of one control tick written with python-can, for comparison with recd.

Per tick: send HOST_CONTROL (every 10th tick), PHASE_VOLTAGE, PHASE_CURRENT to a running
`recd firmware --bus IFACE`, then wait for its LOAD_COMMAND; the time from the first send to the
LOAD_COMMAND is the round trip. Prints one JSON object with p50/p99/max in microseconds.

    python3 rtt.py vcan0 5000
"""
import json
import struct
import sys
import time

import can


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame(can_id, first6, high, counter):
    b = bytes(first6) + bytes([((high & 0xF) << 4) | (counter & 0xF)])
    crc = crc8_j1850(bytes([can_id & 0xFF, can_id >> 8]) + b)
    return can.Message(arbitration_id=can_id, data=b + bytes([crc]), is_extended_id=False)


def main():
    iface = sys.argv[1] if len(sys.argv) > 1 else "vcan0"
    ticks = int(sys.argv[2]) if len(sys.argv) > 2 else 5000
    bus = can.interface.Bus(channel=iface, interface="socketcan")
    rtts = []
    missed = 0
    for k in range(ticks):
        t0 = time.perf_counter()
        if k % 10 == 0:
            bus.send(frame(0x200, struct.pack("<BBhBB", 1, 0, 0, 1, 0), 0, (k // 10) & 0xF))
        bus.send(frame(0x110, struct.pack("<hhh", 500, -250, -250), 0, k & 0xF))
        bus.send(frame(0x120, struct.pack("<hhh", 30, -15, -15), 0, k & 0xF))
        while True:
            msg = bus.recv(timeout=0.05)
            if msg is None:
                missed += 1
                break
            if msg.arbitration_id == 0x100:
                rtts.append((time.perf_counter() - t0) * 1e6)
                break
    bus.shutdown()
    rtts.sort()
    q = lambda p: rtts[min(len(rtts) - 1, int(round((len(rtts) - 1) * p)))] if rtts else None
    print(json.dumps({"ticks": ticks, "missed": missed, "p50": q(0.5), "p99": q(0.99), "max": rtts[-1] if rtts else None}))


if __name__ == "__main__":
    main()
