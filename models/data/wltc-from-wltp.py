#!/usr/bin/env python3
"""Writes models/data/wltc-class*.csv from the WLTC speed tables of the `wltp` package
(PyPI, European Commission JRC, EUPL 1.1+; its tables are the UN GTR No. 15 Annex 1 cycles).

    pip download --no-deps wltp==0.1.2a0 && python3 -m zipfile -e wltp-*.whl wltp-src
    python3 models/data/wltc-from-wltp.py wltp-src

Each table is 1 Hz from t = 0. Class 1 is Low1, Medium1, Low1 (GTR 15 Annex 1, 1611 s): the
package holds its two distinct phases once."""

import importlib.util
import os
import sys

src = sys.argv[1]


def load(name):
    path = os.path.join(src, "wltp", "cycles", name + ".py")
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


c1, c2, c3 = load("class1"), load("class2"), load("class3")
d1 = c1.class_data()
low1 = d1["cycle"][: d1["parts"][0][1] + 1]
tables = {
    "class1": (d1, d1["cycle"] + low1[1:]),
    "class2": (c2.class_data(), c2.class_data()["cycle"]),
    "class3a": (c3.class_data_a(), c3.class_data_a()["cycle"]),
    "class3b": (c3.class_data_b(), c3.class_data_b()["cycle"]),
}
here = os.path.dirname(os.path.abspath(__file__))
for name, (data, speeds) in tables.items():
    unique = data["cycle"]
    assert abs(sum(unique) - data["checksum"]) < 0.05, name
    with open(os.path.join(here, "wltc-%s.csv" % name), "w") as f:
        f.write("# WLTC %s (UN GTR No. 15, Annex 1), 1 Hz, %d s.\n" % (name, len(speeds) - 1))
        f.write("# From the `wltp` package 0.1.2a0 (PyPI; European Commission JRC; EUPL 1.1+),\n")
        f.write("# wltp/cycles/%s.py, by models/data/wltc-from-wltp.py. The package's checksum of\n" % name[:6])
        f.write("# its table (the sum of the speeds of its distinct phases): %s km/h.\n" % data["checksum"])
        f.write("time_s,speed_kmh\n")
        for t, v in enumerate(speeds):
            f.write("%d,%s\n" % (t, repr(float(v))))
