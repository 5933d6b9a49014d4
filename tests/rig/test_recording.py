"""labkit.rig.recording: rows placed by board time, the file written as they come, the plan
checked sample by sample (the host's and the offline board's recordings)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.errors import RigError
from labkit.rig import protocol as p


def test_recording_rows_follow_board_time_across_gaps_wraps_and_resets():
    """The row placement behind every recording, fed frames directly."""
    from labkit.rig.recording import Recording

    def sample(us, y):
        return p.Sample(time_us=us & 0xFFFFFFFF, u=1.0, y=float(y), r=0.0)

    rec = Recording(6, 1e-3, {})
    start = (1 << 32) - 2000  # the board clock wraps at 2**32 µs in the middle
    for k in (0, 1, 3, 4):    # the sample at k = 2 is lost
        rec.add(sample(start + 1000 * k, y=k))
    rec.add(sample(start + 1000 * 4, y=99))  # a repeat of the last one changes nothing
    rec.add(sample(start + 1000 * 5, y=5))
    assert rec.full and rec.lost_rows == [2]
    np.testing.assert_array_equal(rec.rows[:, 2], [0, 1, np.nan, 3, 4, 5])
    np.testing.assert_allclose(rec.rows[:, 0], np.arange(6) * 1e-3)
    reset = Recording(10, 1e-3, {})
    reset.add(sample(5_000_000, y=0))
    with pytest.raises(RigError, match="clock went back from 5000000 to 10000 µs.*reset"):
        reset.add(sample(10_000, y=1))  # a rebooted board starts its clock again
    stalled = Recording(10, 1e-3, {})
    stalled.add(sample(0, y=0))
    with pytest.raises(RigError, match="clock jumped by 2 s.*reset"):
        stalled.add(sample(2_000_000, y=1))
