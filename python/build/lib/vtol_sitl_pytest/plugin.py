"""The pytest plugin: the `vtol_sitl` fixture and the `vtol_sitl` marker."""
import pytest

from .sitl import start_sitl


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "vtol_sitl(speedup=10, vehicle=None, controller=None, args=(), hold=True): "
        "how the vtol_sitl fixture starts its vehicle",
    )


@pytest.fixture
def vtol_sitl(request):
    """A `vtol-sitl run` on free ports for this test, stopped after it. Yields a `Sitl`:
    `.pymavlink` ("udpin:127.0.0.1:P") and `.mavsdk` ("udpin://127.0.0.1:Q") are the
    connection strings, `.ports` the SITL's ports."""
    marker = request.node.get_closest_marker("vtol_sitl")
    kwargs = dict(marker.kwargs) if marker else {}
    s = start_sitl(**kwargs)
    try:
        yield s
    finally:
        s.stop()
