"""An exported SSP of Co-Simulation FMUs run by fmpy's ``simulate_ssp`` and by quadform.

Both run every FMU's own doStep on one fixed 1 ms grid with the inputs held over the step,
from outputs exchanged at the step's start (Jacobi coupling). fmpy records the connector values
after the step from t_k in its row k (quadform: row k + 1), starts every connector at 0.0 for the
first step (quadform: at the initial outputs), and records a feedthrough output as computed with
the inputs held over the step. With those three known differences written out, the trajectories
agree to 1e-12 (here: exactly); uncoupled components agree to the bit.
"""
from __future__ import annotations

import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

import quadform
from quadform.ssp import export_ssp, load

from .conftest import DATA

H, N = 1e-3, 2000


def test_fmpy_simulate_ssp_matches_quadform(tmp_path):
    ssp = export_ssp(DATA / "cs_system.yaml", tmp_path / "cs.ssp")
    assert read_ssd(str(ssp)).system.elements  # fmpy's reader validates the SSD too
    q = quadform.run(load(ssp))
    assert q.t.size == N + 1
    r = simulate_ssp(str(ssp), stop_time=2.0, step_size=H,
                     parameter_set=read_ssv(str(ssp), resource="resources/parameters.ssv"))
    after = slice(1, N + 1)  # quadform's rows at t_1 .. t_N
    for fm, qv in {"src.y": q["src.y"], "count.counter": q["count.counter"], "air.z": q["air.p"][:, 2],
                   "air.vz": q["air.v"][:, 2]}.items():  # states of uncoupled components
        assert np.array_equal(r[fm][:N], qv[after]), fm
    y0 = q["src.y"][0]
    assert y0 > 1.0  # the first step's input that fmpy takes as 0.0 matters: x is short by h y(0)
    assert np.max(np.abs(r["demo.x"][:N] + H * y0 - q["demo.x"][after])) < 1e-12
    assert abs(r["demo.x"][N - 1] - q["demo.x"][N]) > 0.5 * H * y0
    for name in ("demo.real_out", "demo.int_out"):  # feedthrough of the inputs held over the step
        assert np.max(np.abs(r[name][1:N] - q[name][1:N])) < 1e-12, name
    assert np.array_equal(r["demo.int_in"][:N], q["count.counter"][after])  # set for the next step
    assert q["count.counter"][-1] == 3.0 and q["demo.int_out"][-1] == 6.0
