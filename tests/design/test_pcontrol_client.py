"""A client of the documented python-control API: build the loop, run it with a named gain, compare.

Written as a user would write it (README, "python-control systems and local
analysis"): only ``closed_loop_system``, ``Scenario``, python-control itself
and ``dsclab.verify.simulate`` (the function behind ``dsclab simulate``).
"""

import control
import numpy as np

from dsclab.design.pcontrol import closed_loop_system
from dsclab.design.scenario import Scenario
from dsclab.verify import simulate

#: Measured: 5e-10 in S11, 1e-9 in S12 (LSODA and DOP853 agree to 1e-12, so this is the
#: error of simulate's fixed 1 ms RK4 step).  100x that still fails by far for a gain
#: that does not reach the controller: k2 = 3 instead of 6 moves S1 by 0.2, and starting
#: the filters on X(0) of k2 = 3 moves it by 0.05.
TOL = 1e-7


def test_client_runs_named_gains_and_matches_simulate():
    scenario = Scenario.load("paper").with_noise(False).with_simulation(duration=5.0)
    cl = closed_loop_system(scenario)              # a control.InterconnectedSystem
    params = {"k2": 6.0}                           # any gain or physical parameter, by name
    T = np.linspace(0.0, 5.0, 5001)                # the simulator's 1 ms grid
    resp = control.input_output_response(
        cl, T, 0.0, cl.initial_state(params=params), params=params,   # τ_d = 0
        solve_ivp_method="LSODA", solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})

    ref = simulate(scenario.replace(gains=scenario.gains.replace(k2=6.0)))
    np.testing.assert_array_equal(resp.time, ref.t)
    np.testing.assert_allclose(resp.outputs["S11"], ref.S1[0], rtol=0, atol=TOL)
    np.testing.assert_allclose(resp.outputs["S12"], ref.S1[1], rtol=0, atol=TOL)
    # the comparison can fail: the paper's k2 = 3 is far from this run
    assert np.abs(simulate(scenario).S1[0:2] - ref.S1[0:2]).max() > 1000 * TOL
