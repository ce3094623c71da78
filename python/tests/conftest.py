import pytest

import softtouch


@pytest.fixture(scope="session")
def concrete_proposed():
    """One 10 s run of the paper's proposal on concrete (shared by several tests)."""
    return softtouch.simulate("concrete", "proposed")
