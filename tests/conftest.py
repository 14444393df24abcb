import pytest

from validation import fmu_build


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Both FMUs, built once per test session from the sources in fmu_src/."""
    return fmu_build.build(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmu2(fmus):
    return fmus[2]


@pytest.fixture(scope="session")
def fmu3(fmus):
    return fmus[3]
