import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def table1():
    from rnc.robot import Robot

    return Robot.table1()
