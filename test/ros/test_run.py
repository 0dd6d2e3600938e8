"""scripts/run, the README's main job, run as it is written there.

A module of its own: it serves /muscle, as the muscle_node fixture of other modules
does, and pytest ends a module's fixtures before the next module starts.
"""

import pytest

from rostest_support import ROOT, NodeProcess
from sfm_muscle.srv import PredictForce

# the pip route's main job: a clone that scripts/setup set up (in a ROS workspace's
# colcon test the source folder has no .venv/, and ros2 launch is that route's)
pytestmark = pytest.mark.skipif(not (ROOT / '.venv').is_dir(),
                                reason=f'no .venv/ in {ROOT}: scripts/run is the pip '
                                'route, tested from a clone that scripts/setup set up')


def test_scripts_run_serves_the_prototype_and_stops_on_ctrl_c(probe):
    # one line of its own, the node's INFO line, the prototype served in /muscle;
    # Ctrl-C (SIGINT to its group) ends it with exit 0
    node = NodeProcess('/muscle', command=[str(ROOT / 'scripts' / 'run')], params_file=None)
    try:
        response = probe.call(PredictForce, '/muscle/predict_force',
                              PredictForce.Request(pressure=3e5, length=0.095))
        assert response.success
        assert response.force == pytest.approx(1859.5748548907684, rel=1e-12)
    finally:
        code, output = node.stop()
    assert code == 0, output
    assert 'scripts/run: muscle_node in /muscle with config/prototype.yaml' in output
    assert 'serving the muscle model (l0 = 0.1 m' in output and 'Traceback' not in output
