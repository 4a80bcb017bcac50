#!/usr/bin/env python3
"""Independent reference for the codec's golden vectors (docs/contract.md section 3).

Written from the spec alone, without the Rust code: a bit-by-bit CRC-8/SAE-J1850 and
struct.pack for the little-endian fields. Writes `vectors.log` (candump -l format) and
`vectors.expect` (the decoded fields, one line per frame). Re-run after a protocol change:
    python3 firmware/tests/golden/gen_vectors.py
"""
import os
import struct

def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF

assert crc8_j1850(b"123456789") == 0x4B

def frame(can_id, first6, high_nibble, counter):
    b = bytearray(first6) + bytes([((high_nibble & 0xF) << 4) | (counter & 0xF)])
    crc = crc8_j1850(bytes([can_id & 0xFF, can_id >> 8]) + bytes(b))
    return bytes(b) + bytes([crc])

vectors = []  # (id, payload, expect-line)

def add(can_id, first6, high, counter, expect):
    vectors.append((can_id, frame(can_id, first6, high, counter), f"{expect} counter={counter}"))

# LOAD_COMMAND: loads u16 0.01 ohm; state in the high nibble.
for corner, loads, state, ctr in [(0, (0, 2100, 0xFFFF), 2, 0), (0, (1667, 1667, 1667), 2, 15), (3, (0, 0, 0), 3, 7)]:
    add(0x100 + corner, struct.pack("<HHH", *loads), state, ctr,
        f"corner={corner} LOAD_COMMAND load_raw={list(loads)} state={state}")
# PHASE_VOLTAGE / PHASE_CURRENT: i16, saturated flag in bit 4 of byte 6.
for corner, raw, sat, ctr in [(0, (5000, -2500, -2500), 0, 1), (1, (-32768, 32767, 0), 1, 9)]:
    add(0x110 + corner, struct.pack("<hhh", *raw), sat, ctr, f"corner={corner} PHASE_VOLTAGE raw={list(raw)} saturated={sat}")
    add(0x120 + corner, struct.pack("<hhh", *raw), sat, ctr, f"corner={corner} PHASE_CURRENT raw={list(raw)} saturated={sat}")
# HOST_CONTROL: mode, weight, body velocity i16 mm/s, enable|reset<<1, reserved 0.
for corner, mode, w, vb, en, rst, ctr in [(0, 1, 0, 123, 1, 0, 3), (2, 3, 128, -456, 1, 1, 12), (0, 0, 0, 0, 0, 0, 0)]:
    add(0x200 + corner, struct.pack("<BBhBB", mode, w, vb, en | (rst << 1), 0), 0, ctr,
        f"corner={corner} HOST_CONTROL mode={mode} blend_weight={w} body_velocity_mmps={vb} enable={en} fault_reset={rst}")
# FW_STATUS: state, faults u16, velocity i16, power u8.
for corner, st, faults, v, p, ctr in [(0, 2, 0, -170, 30, 4), (0, 3, 0x0005, 12, 0, 5)]:
    add(0x210 + corner, struct.pack("<BHhB", st, faults, v, p), 0, ctr,
        f"corner={corner} FW_STATUS state={st} faults={faults} velocity_mmps={v} load_power_half_w={p}")
# STAGE_STATUS: temp i16 0.1 C, dc link u16 0.1 V, hardware short bit.
for corner, t, dc, hs, ctr in [(0, 253, 480, 0, 6), (1, -400, 0, 1, 14)]:
    add(0x220 + corner, struct.pack("<hHBB", t, dc, hs, 0), 0, ctr,
        f"corner={corner} STAGE_STATUS coil_temp_decidegc={t} dc_link_decivolt={dc} hardware_short={hs}")
# RIG frames: not offset by the corner.
add(0x300, struct.pack("<ih", -4500, 424), 0, 2, "corner=0 RIG_SETPOINT displacement_um=-4500 velocity_mmps=424")
add(0x301, struct.pack("<hi", -1500, 4500), 0, 8, "corner=0 RIG_FEEDBACK force_n=-1500 displacement_um=4500")

# SIM_CLOCK (simulation only, extends section 3): time u48 in us; end of simulation in bit 4.
for corner, t, end, ctr in [(0, 0, 0, 0), (1, 1180000000, 1, 11), (0, 2**48 - 1, 0, 15)]:
    add(0x230 + corner, struct.pack("<Q", t)[:6], end, ctr, f"corner={corner} SIM_CLOCK time_us={t} end={end}")

here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "vectors.log"), "w") as log, open(os.path.join(here, "vectors.expect"), "w") as exp:
    for k, (can_id, payload, expect) in enumerate(vectors):
        log.write(f"({1700000000 + k // 1000}.{k % 1000 * 1000:06d}) vcan0 {can_id:03X}#{payload.hex().upper()}\n")
        exp.write(expect + "\n")
