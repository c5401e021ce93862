"""link.geodesy: the local tangent plane about home."""

import random

import pytest

from controller.model.home import DEFAULT_HOME

from link.geodesy import Home


def test_round_trip_is_exact_over_mission_ranges():
    home = Home(*DEFAULT_HOME)
    rng = random.Random(1)
    worst = 0.0
    for _ in range(2000):
        ned = (rng.uniform(-10000, 10000), rng.uniform(-10000, 10000), rng.uniform(-1000, 50))
        back = home.to_ned(*home.to_geodetic(*ned))
        worst = max(worst, max(abs(a - b) for a, b in zip(ned, back)))
    assert worst < 1e-6


def test_home_is_the_origin_and_axes_point_north_east_down():
    home = Home(-33.9, 151.2, 20.0)
    assert home.to_ned(home.lat, home.lon, home.alt) == pytest.approx((0, 0, 0), abs=1e-9)
    lat, lon, alt = home.to_geodetic(1000.0, 0.0, 0.0)
    assert lat > home.lat and lon == pytest.approx(home.lon, abs=1e-12)
    lat, lon, alt = home.to_geodetic(0.0, 1000.0, 0.0)
    assert lon > home.lon and lat == pytest.approx(home.lat, abs=1e-6)
    _, _, alt = home.to_geodetic(0.0, 0.0, -50.0)
    assert alt == pytest.approx(70.0, abs=1e-6)


def test_one_degree_of_latitude_is_about_111_km():
    home = Home(45.0, 7.0, 0.0)
    n, e, d = home.to_ned(45.5, 7.0, 0.0)
    assert n == pytest.approx(55_555, rel=0.01)  # half a degree at 45 deg: ~55.5 km
    assert abs(e) < 1e-6
    assert d == pytest.approx(n * n / (2 * 6.37e6), rel=0.05)  # the earth curves away: down > 0


@pytest.mark.parametrize("text", ["1,2", "a,b,c", "95,0,0", "0,200,0", "nan,0,0"])
def test_bad_home_is_refused(text):
    with pytest.raises(ValueError):
        Home.parse(text)


def test_home_parses():
    assert Home.parse(" 47.1, 8.5 ,400") == Home(47.1, 8.5, 400.0)
