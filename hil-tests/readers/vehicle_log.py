"""A synthetic drive log from a test car, written with the tools a test engineer has.

cantools reads the small vehicle DBC below (made for the test: a multiplexed Motorola speed
signal, a signed Intel signal on a 29-bit identifier, a speed in mph, an engine speed in rpm,
and a test-track road class)
and writes it out as `vehicle.dbc` in its own DBC dialect; it encodes every frame. python-can
writes the frames as candump (`drive.log`), Vector ASC (`drive.asc`) and BLF (`drive.blf`), and
`gap.log` is the candump with the speed message missing from 100 s to 103 s.

The vehicle speed follows the speed table given (`time_s,speed_kmh` CSV, 1 Hz: WLTC class 3b)
linearly interpolated, sampled at RATE_HZ, so the log's speed trace is the table's own up to the
signal's resolution (0.01 km/h; 0.01 mph). The body acceleration is a sine of BODY_ACCEL_AMPL_MPS2
at BODY_ACCEL_HZ on 1 g (an accelerometer's z axis); the road class (ISO 8608 index) is B before
ROAD_SWITCH_S and D from then on, sent at 1 Hz.

usage: vehicle_log.py OUT_DIR SPEED_CSV [RATE_HZ [END_S]]   (20 Hz, the whole table)

The shipped example (host/vehicle/data/, docs/vehicle-logs.md) is `... 10 60`: the first minute.
"""

import csv
import math
import pathlib
import sys

import can
import cantools

DBC = """VERSION ""

NS_ :

BS_:

BU_: ESP BCM ECU

BO_ 416 ESP_Speed: 8 ESP
 SG_ Page M : 0|4@1+ (1,0) [0|15] "" BCM
 SG_ VehicleSpeed m0 : 15|16@0+ (0.01,0) [0|655.35] "km/h" BCM
 SG_ LongAccel m0 : 39|12@0- (0.01,0) [-20.48|20.47] "m/s^2" BCM
 SG_ WheelSpeedFL m1 : 15|16@0+ (0.01,0) [0|655.35] "km/h" BCM

BO_ 2566853172 Body_Accel: 8 BCM
 SG_ BodyAccelZ : 0|16@1- (0.001,0) [-32.768|32.767] "m/s^2" ESP

BO_ 768 Track_Info: 1 BCM
 SG_ RoadClass : 0|4@1+ (1,0) [0|7] "" ESP

BO_ 192 Engine_Data: 8 ECU
 SG_ EngineSpeed : 0|16@1+ (0.25,0) [0|16383.75] "rpm" ESP
 SG_ VehicleSpeedMph : 16|16@1+ (0.01,0) [0|655.35] "mph" ESP
"""

START_S = 1797936627.0
BODY_ACCEL_HZ = 0.5
BODY_ACCEL_AMPL_MPS2 = 1.0
ROAD_SWITCH_S = 900.0


def table(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    header = [c.strip() for c in rows[0]]
    t, v = header.index("time_s"), header.index("speed_kmh")
    return [(float(r[t]), float(r[v])) for r in rows[1:]]


def speed_at(points, t, cursor):
    while cursor[0] + 2 < len(points) and points[cursor[0] + 1][0] <= t:
        cursor[0] += 1
    (t0, v0), (t1, v1) = points[cursor[0]], points[cursor[0] + 1]
    f = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    return v0 + f * (v1 - v0)


def frames(db, points, rate_hz):
    esp = db.get_message_by_name("ESP_Speed")
    body = db.get_message_by_name("Body_Accel")
    engine = db.get_message_by_name("Engine_Data")
    track = db.get_message_by_name("Track_Info")
    end_s = points[-1][0]
    cursor = [0]
    k = 0
    while k / rate_hz <= end_s + 1e-9:
        t = k / rate_hz
        v = speed_at(points, t, cursor)
        at = START_S + t
        data = esp.encode({"Page": 0, "VehicleSpeed": v, "LongAccel": -1.25})
        yield can.Message(timestamp=at, arbitration_id=esp.frame_id, data=data,
                          is_extended_id=False, channel=0)
        data = esp.encode({"Page": 1, "WheelSpeedFL": min(v * 1.01, 655.0)})
        yield can.Message(timestamp=at + 0.002, arbitration_id=esp.frame_id, data=data,
                          is_extended_id=False, channel=0)
        data = engine.encode({"EngineSpeed": 800 + 30 * v, "VehicleSpeedMph": v / 1.609344})
        yield can.Message(timestamp=at + 0.005, arbitration_id=engine.frame_id, data=data,
                          is_extended_id=False, channel=0)
        accel = 9.81 + BODY_ACCEL_AMPL_MPS2 * math.sin(2 * math.pi * BODY_ACCEL_HZ * t)
        data = body.encode({"BodyAccelZ": accel})
        yield can.Message(timestamp=at + 0.007, arbitration_id=body.frame_id, data=data,
                          is_extended_id=True, channel=0)
        if k % round(rate_hz) == 0:
            data = track.encode({"RoadClass": 1 if t < ROAD_SWITCH_S else 3})
            yield can.Message(timestamp=at + 0.009, arbitration_id=track.frame_id, data=data,
                              is_extended_id=False, channel=0)
        k += 1


def write(path, messages):
    with can.Logger(str(path)) as log:
        for m in messages:
            log.on_message_received(m)


def main():
    out = pathlib.Path(sys.argv[1])
    points = table(sys.argv[2])
    rate_hz = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
    if len(sys.argv) > 4:
        points = [p for p in points if p[0] <= float(sys.argv[4])]
    out.mkdir(parents=True, exist_ok=True)
    db = cantools.database.load_string(DBC, database_format="dbc")
    (out / "vehicle.dbc").write_text(db.as_dbc_string())
    # The same drive as a CSV cycle with the road classes the log's Track_Info carries.
    with open(out / "drive-classes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "speed_kmh", "road_class"])
        for t, v in points:
            w.writerow([t, v, "B" if t < ROAD_SWITCH_S else "D"])
    # Encoded once, written four times.
    messages = list(frames(db, points, rate_hz))
    for name in ("drive.log", "drive.asc", "drive.blf"):
        write(out / name, messages)
    speed_id = db.get_message_by_name("ESP_Speed").frame_id
    write(out / "gap.log", [m for m in messages if not (
        m.arbitration_id == speed_id and m.data[0] & 0xF == 0
        and 100.0 <= m.timestamp - START_S < 103.0)])
    print("ok")


if __name__ == "__main__":
    main()
