"""Pulse metrics of a crash test computed by pyisomme alone, for the cross-checks in
tests/test_pyisomme.py and tests/test_nhtsa.py.

Runs in its own environment (pyisomme pins numpy 1.26, which crashfmu cannot share), so it
imports nothing of crashfmu. Usage:
    python pyisomme_metrics.py TEST_FOLDER CODE V0_M_S      an ISO-MME test, read by pyisomme
    python pyisomme_metrics.py --nhtsa V0_M_S FILE...       NHTSA channel files (time [s] and
                                                            value [g], tab-separated), read
                                                            here with numpy; several: their mean
Prints JSON: the acceleration as read and at CFC 60 [m/s^2] on its time axis [s], the peak
deceleration [g], the 3 ms clip (cumulative) [g] and the OLC [g, 9.81]; and, from
pyisomme's integration of the CFC 60 trace from t = 0 (where its integral is set to v0,
then to 0 for the displacement), the delta-V [m/s], the time of zero velocity t_m [s] and
the dynamic crush [m].
"""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np
import pandas as pd
from pyisomme import Channel, Isomme
from pyisomme.calculate import calculate_olc
from pyisomme.calculate.xms import calculate_xms

CODE = "10VEHCCG0000ACXP"  # for NHTSA files, which have no ISO code: vehicle X, unfiltered


def nhtsa_channel(files: list[str]) -> Channel:
    """The mean of NHTSA channel files, sample by sample, as a pyisomme channel in g."""
    columns = [np.loadtxt(f, delimiter="\t") for f in files]
    time = columns[0][:, 0]
    for other in columns[1:]:
        if not np.array_equal(other[:, 0], time):
            raise SystemExit("the channel files are sampled at different times")
    values = np.mean([c[:, 1] for c in columns], axis=0)
    return Channel(CODE, pd.DataFrame(values, index=time), unit="g")


def metrics(raw: Channel, v0: float) -> dict[str, object]:
    filtered = raw.cfc("D").convert_unit("m/s^2")
    deceleration = -filtered
    peak = float(np.max(deceleration.get_data())) / 9.80665
    clip = calculate_xms(deceleration, 3, method="C")
    velocity = filtered.integrate(x_0=v0)
    displacement = velocity.integrate(x_0=0.0)
    olc, _ = calculate_olc(velocity)  # the OLC channel holds one value, in g of 9.81
    t = np.asarray(velocity.data.index, dtype=float)
    v, x = velocity.get_data(), displacement.get_data()
    after = t >= 0.0
    # t_m: the first zero of pyisomme's velocity after t = 0, linear between its samples.
    i = int(np.flatnonzero(after & (v <= 0.0))[0])
    t_m = t[i - 1] + (t[i] - t[i - 1]) * v[i - 1] / (v[i - 1] - v[i])
    return {
        "time": [float(s) for s in filtered.data.index],
        "raw": [float(a) for a in raw.convert_unit("m/s^2").get_data()],
        "acceleration": [float(a) for a in filtered.get_data()],
        "velocity": [float(s) for s in v],
        "displacement": [float(s) for s in x],
        "peak_g": peak,
        "clip_3ms_g": float(np.ravel(clip.get_data())[0]) / 9.80665,
        "olc_g": float(np.ravel(olc.get_data())[0]),
        "delta_v": float(v0 - np.min(v[after])),
        "t_m": float(t_m),
        "dynamic_crush": float(np.max(x[after])),
    }


def main(argv: list[str]) -> None:
    warnings.simplefilter("ignore")  # pyisomme's own deprecation notices are not ours
    if argv[0] == "--nhtsa":
        raw, v0 = nhtsa_channel(argv[2:]), float(argv[1])
    else:
        folder, code, v0 = argv[0], argv[1], float(argv[2])
        test = Isomme().read(folder)
        raw = test.get_channel(code, filter=False, calculate=False, differentiate=False,
                               integrate=False)
        if raw is None:
            raise SystemExit(f"pyisomme finds no channel {code} in {folder}")
    print(json.dumps(metrics(raw, v0)))


if __name__ == "__main__":
    main(sys.argv[1:])
