import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def table1():
    from rnc.catalog import load_robot

    return load_robot("table1")
