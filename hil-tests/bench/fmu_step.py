"""Cost of one FMU step of 1 ms through FMPy's C calls, against the same tick in `recd sim`.

    target/tmp/py-fmpy/bin/python hil-tests/bench/fmu_step.py rec-damper.fmu target/release/recd

Interleaved rounds in one run (the machine is noisy): each round times 20,000 FMU steps (the
importer's set inputs, doStep of 1 ms, get the force; doStep alone; one trivial call, FMPy's
own cost of a call) and one
`recd sim --duration 20` (its loop's wall time per tick: the same closed loop of stage,
frames and firmware, with the quarter car as its plant). Prints each round and the medians'
ratio.
"""
import json, math, statistics, subprocess, sys, time
from fmpy import read_model_description, extract

fmu_path, recd = sys.argv[1], sys.argv[2]
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 5
steps = 20000
md = read_model_description(fmu_path)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(fmu_path)
if md.fmiVersion.startswith('3'):
    from fmpy.fmi3 import FMU3Slave as Slave
else:
    from fmpy.fmi2 import FMU2Slave as Slave


def fmu_round(mode):
    s = Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier='recd_damper', instanceName='b')
    s.instantiate()
    v3 = md.fmiVersion.startswith('3')
    if v3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    s.exitInitializationMode()
    set_real = s.setFloat64 if v3 else s.setReal
    get_real = s.getFloat64 if v3 else s.getReal
    inputs = [vr['piston_velocity'], vr['piston_position']]
    out = [vr['damper_force']]
    w = 2 * math.pi * 15
    start = time.perf_counter()
    for k in range(steps):
        t = k * 1e-3
        if mode == 'call':
            # One trivial C call through FMPy: what any call costs the importer.
            get_real([vr['time']])
            continue
        if mode == 'io':
            set_real(inputs, [4.5e-3 * w * math.cos(w * t), 4.5e-3 * math.sin(w * t)])
        s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
        if mode == 'io':
            get_real(out)
    per_step_us = (time.perf_counter() - start) / steps * 1e6
    s.terminate()
    s.freeInstance()
    return per_step_us


def sim_round():
    o = subprocess.run([recd, 'sim', '--duration', str(steps / 1000), '--json'], capture_output=True, check=True)
    summary = json.loads(o.stdout)
    return summary['wall_time_s'] / steps * 1e6


rows = []
for r in range(rounds):
    row = (fmu_round('io'), fmu_round('step'), fmu_round('call'), sim_round())
    rows.append(row)
    print('round %d: FMU step via FMPy %.2f us (doStep alone %.2f us, one trivial call %.2f us), recd sim tick %.2f us' % ((r + 1,) + row))
full, bare, call, sim = (statistics.median(c) for c in zip(*rows))
print('median: FMU step %.2f us, doStep alone %.2f us, one trivial call %.2f us, recd sim tick %.2f us' % (full, bare, call, sim))
print('ratio FMU step / recd sim tick: %.2f (doStep alone: %.2f; doStep less a trivial call: %.2f)' % (full / sim, bare / sim, (bare - call) / sim))
