"""An MF4 file that recd wrote, read by asammdf as an analysis engineer reads it.

usage: mf4_check.py FILE.mf4 CANDUMP.log DBC

Prints one JSON object: the frames of the CAN bus-logging group (count, and the first frame
where identifier, payload or time relative to the first frame differs from the candump of the
same run, if any), the plant channels' units, and the DBC's signals decoded by asammdf's
`extract_bus_logging` (canmatrix reads the DBC) compared with the same signals decoded from the
candump by cantools: how many signals and samples were compared and the largest difference.
"""

import json
import sys

import can
import cantools
import numpy as np
from asammdf import MDF


def main():
    path, candump, dbc_path = sys.argv[1:4]
    mdf = MDF(path)
    ref = list(can.LogReader(candump))
    t0 = ref[0].timestamp
    out = {"version": mdf.version, "groups": len(mdf.groups)}
    bus = next(
        i for i, g in enumerate(mdf.groups) if "CAN_DataFrame" in [c.name for c in g.channels]
    )
    ids = mdf.get("CAN_DataFrame.ID", group=bus)
    data = mdf.get("CAN_DataFrame.DataBytes", group=bus).samples
    lengths = mdf.get("CAN_DataFrame.DataLength", group=bus).samples
    out["frames"] = len(ids.samples)
    out["first_difference"] = None
    for k, m in enumerate(ref[: len(ids.samples)]):
        got = (int(ids.samples[k]), bytes(data[k][: int(lengths[k])]).hex(),
               round((ids.timestamps[k] - ids.timestamps[0]) * 1e6))
        want = (m.arbitration_id, bytes(m.data).hex(), round((m.timestamp - t0) * 1e6))
        if got[:2] != want[:2] or abs(got[2] - want[2]) > 1:
            out["first_difference"] = [k, list(got), list(want)]
            break
    out["units"] = {
        c.name: mdf.get(c.name, group=i).unit
        for i, g in enumerate(mdf.groups)
        if i != bus
        for c in g.channels
    }
    db = cantools.database.load_file(dbc_path)
    names = [s.name for msg in db.messages for s in msg.signals]
    unique = {n for n in names if names.count(n) == 1}
    expected = {}
    for m in ref:
        try:
            msg = db.get_message_by_frame_id(m.arbitration_id)
        except KeyError:
            continue
        for name, value in msg.decode(m.data, decode_choices=False).items():
            if name in unique:
                expected.setdefault(name, []).append(float(value))
    decoded = mdf.extract_bus_logging({"CAN": [(dbc_path, 0)]}, ignore_value2text_conversion=True)
    signals, samples, worst = 0, 0, 0.0
    for name, want in expected.items():
        got = decoded.get(name).samples
        if got.dtype.kind in "SUO":
            # A signal with a value table: asammdf gives its texts; the numbers are the raw.
            got = decoded.get(name, raw=True).samples
        got = got.astype(float)
        if len(got) != len(want):
            out.setdefault("count_mismatch", []).append([name, len(got), len(want)])
            continue
        signals += 1
        samples += len(want)
        worst = max(worst, float(np.max(np.abs(got - np.array(want)))))
    out["signals_compared"] = signals
    out["samples_compared"] = samples
    out["max_difference"] = worst
    print(json.dumps(out))


if __name__ == "__main__":
    main()
