"""The test files a user of the pytest plugin writes (only its fixture and marker and the public API),
shared by tests/test_pytest_plugin.py and tests/test_fresh_install.py."""

USER_TESTS = '''
import json
import os
from pathlib import Path

import pytest
from sitl.api import SpiralMissionSpec, landed, spiral_mission

SHORT = spiral_mission(SpiralMissionSpec(radius=2.0, period=12.0, turns=0.5, samples_per_turn=8))
OUT = Path(os.environ["VTOL_TEST_OUT"])


@pytest.mark.vtol(mission=SHORT)
@pytest.mark.parametrize("vtol_vehicle", [{"controller": "wang_su_repaired"}, {"controller": "se3"},
                                          {"controller": "backstepping"}, {"disturbance": "paper"}], indirect=True)
def test_short_spiral(vtol_vehicle):
    v = vtol_vehicle
    v.upload_mission()
    v.start_mission()
    v.run_until(landed, sim_timeout=120)
    fig = v.figures()
    assert fig.landed and fig.items_reached == len(SHORT.items)
    (OUT / f"{v.controller}-{v.disturbance}.json").write_text(json.dumps({"digest": fig.digest, "folder": str(v.folder),
                                                          "prefix": v.keys.prefix}))
'''

FAILING_TEST = '''
import pytest
from sitl.api import spiral_mission


@pytest.mark.vtol(spiral_mission(), controller="se3")
def test_deliberately_failing(vtol_vehicle):
    assert vtol_vehicle.controller == "se3"
    vtol_vehicle.upload_mission()
    vtol_vehicle.start_mission()
    vtol_vehicle.run_for(2.0)
    assert vtol_vehicle.state.altitude_m > 100, "fails on purpose"
'''
