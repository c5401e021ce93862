"""The pytest plugin: a fresh simulated vehicle per test (entry point ``pytest11``: ``sitl.pytest_plugin``).

Installed with the package; pytest loads it by itself. It gives:

- the fixture ``vtol_vehicle``: a ``sitl.api.Vehicle`` (stepped clock unless
  told otherwise) started for the test and closed after it;
- the marker ``@pytest.mark.vtol(mission=None, controller=None, ...)``: the
  fixture's options, the keyword arguments of ``sitl.api.Vehicle``
  (``mission``, ``controller``, ``disturbance``, ``home``, ``speed``,
  ``seed``, ``estimator``, ``sensors``, ``wind``, ...); a first positional
  argument is the mission. On the test, its class or its module (the
  nearest wins);
- indirect parametrisation, ``@pytest.mark.parametrize("vtol_vehicle",
  [{"controller": "se3"}, ...], indirect=True)``: a dict of options, or a
  mission; it wins over the marker;
- the options ``--vtol-speed S`` (every vehicle that does not set ``speed``
  runs free at S times the wall clock; ``step``, the default: stepped) and
  ``--vtol-keep`` (keep every test's artifacts; by default only a failing
  test's are kept).

A relative mission path is looked up next to the test file first, then in
the working folder. Each test's artifacts (``gcs.tlog``, ``vehicle.tlog``,
the full-rate record, the plots, the processes' logs) are in a folder of its
own under pytest's temporary folder; when a test fails its report gets a
section "vtol-sitl artifacts" with their paths (the record and plots are
written then), and ``record_property("vtol_artifacts", folder)`` puts the
folder in JUnit XML. Every vehicle has its own ports, zenoh key prefix and
folder, so ``pytest -n N`` (pytest-xdist) runs them side by side.

Examples
--------
A test file::

    import pytest
    from sitl.api import landed, spiral_mission

    @pytest.mark.vtol(mission=spiral_mission())
    def test_spiral(vtol_vehicle):
        vtol_vehicle.upload_mission()
        vtol_vehicle.start_mission()
        vtol_vehicle.run_until(landed, sim_timeout=300)
        assert max(vtol_vehicle.figures().rms_m) < 0.05

    @pytest.mark.parametrize("vtol_vehicle", [{"controller": "se3"}, "flights/survey.plan"], indirect=True)
    def test_each(vtol_vehicle):
        ...

run with ``pytest -n 2 --vtol-keep``.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

__all__ = ["pytest_addoption", "pytest_configure", "pytest_runtest_makereport", "vtol_vehicle",
           "vehicle_options", "artifact_text"]

_VEHICLE = pytest.StashKey()
_REPORTS = pytest.StashKey()
_SPEED = pytest.StashKey()


def pytest_addoption(parser) -> None:
    group = parser.getgroup("vtol-sitl", "simulated vehicles (vtol_vehicle fixture)")
    group.addoption("--vtol-speed", default=None, metavar="S",
                    help="run each vtol_vehicle that does not set its speed free at S x the wall clock "
                         "(0: as fast as lockstep allows); 'step' (default): stepped clock")
    group.addoption("--vtol-keep", action="store_true", default=False,
                    help="keep every test's vehicle artifacts (default: only those of failing tests)")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers",
        "vtol(mission=None, controller=None, disturbance=None, home=None, speed=None, seed=0, ...): "
        "options of the vtol_vehicle fixture (keyword arguments of sitl.api.Vehicle)")
    config.stash[_SPEED] = _speed_option(config)  # a bad --vtol-speed stops the run before any test


def _speed_option(config):
    raw = config.getoption("--vtol-speed")
    if raw is None or str(raw).lower() == "step":
        return None
    try:
        speed = float(raw)
    except ValueError:
        raise pytest.UsageError(f"--vtol-speed {raw!r}: a number >= 0, or 'step'") from None
    if not speed >= 0:
        raise pytest.UsageError(f"--vtol-speed {raw!r}: a number >= 0, or 'step'")
    return speed


def vehicle_options(request) -> dict:
    """The ``sitl.api.Vehicle`` keyword arguments for this test: the markers, then the parametrisation.

    The ``vtol`` markers of the module, the class and the test, in that order
    (a later one wins); then the indirect parameter (a dict of options, or a
    mission); ``speed`` from ``--vtol-speed`` when none is given; a relative
    mission path found beside the test file.

    Parameters
    ----------
    request : pytest.FixtureRequest
        The requesting test's.

    Returns
    -------
    dict
        Keyword arguments for ``sitl.api.Vehicle``.

    Examples
    --------
    >>> @pytest.mark.vtol("flights/survey.plan", controller="se3")
    ... def test_survey(request):
    ...     assert vehicle_options(request)["controller"] == "se3"
    """
    opts: dict = {}
    for mark in reversed(list(request.node.iter_markers("vtol"))):  # module, class, then the test's own
        if mark.args:
            opts["mission"] = mark.args[0]
        opts.update(mark.kwargs)
    param = getattr(request, "param", None)
    if isinstance(param, dict):
        opts.update(param)
    elif param is not None:
        opts["mission"] = param
    if "speed" not in opts:
        opts["speed"] = request.config.stash.get(_SPEED, None)
    mission = opts.get("mission")
    if isinstance(mission, (str, Path)) and not Path(mission).is_absolute():
        beside = Path(request.node.fspath).parent / mission
        if beside.exists():
            opts["mission"] = beside
    return opts


def artifact_text(vehicle) -> str:
    """The artifacts of ``vehicle``, one path a line, by kind."""
    lines = [f"folder: {vehicle.folder}"]
    for kind, paths in vehicle.artifact_paths().items():
        for p in paths:
            lines.append(f"{kind}: {p}")
    return "\n".join(lines)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    item.stash.setdefault(_REPORTS, {})[rep.when] = rep
    vehicle = item.stash.get(_VEHICLE, None)
    if vehicle is None:
        return
    keep = item.config.getoption("--vtol-keep")
    if rep.failed and rep.when in ("setup", "call") and not vehicle._closed:
        try:
            vehicle.write_record(plots=True)  # the record and plots of the flight so far, beside the tlogs
        except Exception as exc:  # the vehicle may be what failed
            rep.sections.append(("vtol-sitl", f"record not written: {exc}"))
    if rep.failed or (keep and rep.when == "call"):
        rep.sections.append(("vtol-sitl artifacts", artifact_text(vehicle)))
        prop = ("vtol_artifacts", str(vehicle.folder))
        if prop not in item.user_properties:  # JUnit XML takes the properties of the item's last report
            item.user_properties.append(prop)


@pytest.fixture
def vtol_vehicle(request, tmp_path_factory):
    """A fresh ``sitl.api.Vehicle`` for this test, closed after it.

    Its options come from ``@pytest.mark.vtol(...)`` and an indirect
    parametrisation (``vehicle_options``). Its artifacts folder is under
    pytest's temporary folder, removed after a passing test unless
    ``--vtol-keep``; a failing test's report lists the artifacts.

    Yields
    ------
    sitl.api.Vehicle
        Started and ready: a STANDBY HEARTBEAT, a position, the controller's
        first state; with the stepped clock standing at t = 0.

    Examples
    --------
    >>> @pytest.mark.vtol(controller="se3")
    ... def test_takeoff(vtol_vehicle):
    ...     vtol_vehicle.gcs.arm(check=True)
    ...     vtol_vehicle.gcs.takeoff(5.0, check=True)
    ...     vtol_vehicle.run_for(15.0)
    ...     assert abs(vtol_vehicle.state.altitude_m - 5.0) < 0.05
    """
    from sitl.api import Vehicle

    opts = vehicle_options(request)
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)[:60]
    folder = tmp_path_factory.mktemp(f"vtol-{name}", numbered=True)
    keep = request.config.getoption("--vtol-keep")
    opts.setdefault("artifacts", folder)
    try:
        vehicle = Vehicle(**opts)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    request.node.stash[_VEHICLE] = vehicle
    try:
        yield vehicle
    finally:
        reports = request.node.stash.get(_REPORTS, {})
        failed = any(r.failed for r in reports.values())
        vehicle.close(write_record=failed or keep, plots=failed or keep)
        if not (failed or keep) and Path(vehicle.folder) == Path(folder).resolve():
            shutil.rmtree(folder, ignore_errors=True)
