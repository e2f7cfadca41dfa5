"""flapjax.status.cut_runs: per-row runs cut after their first failed step."""

import numpy as np

from flapjax.status import Status, cut_runs


def test_runs_end_at_their_first_failed_step():
    sts = np.array([[0, 0, 0], [0, Status.UNSTABLE, Status.UNSTABLE], [Status.NOT_CONVERGED, 0, 0]])
    xs = np.arange(12.0).reshape(3, 4)  # states before each step and after the last
    us = np.arange(9.0).reshape(3, 3)  # one per step
    r = cut_runs(sts, {"x": xs}, {"u": us}, 3)
    assert [list(a["x"]) for a in r] == [[0, 1, 2, 3], [4, 5, 6], [8, 9]]
    assert [list(a["u"]) for a in r] == [[0, 1, 2], [3, 4], [6]]
    assert [a["status"] for a in r] == [Status.OK, Status.UNSTABLE, Status.NOT_CONVERGED]
    assert cut_runs(np.zeros((1, 0), int), {"x": np.zeros((1, 1))}, {"u": np.zeros((1, 0))}, 0)[0]["status"] == 0
