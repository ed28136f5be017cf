"""The weather edge: EPW reading, climate resolution, ground temperatures and BEAR's input series."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from pyenergyplus.dataset import weather_files

from bear_fmu.weather import (
    BEAR_CLIMATES, BEAR_GROUND_TEMPERATURES, BUNDLED_CLIMATE_ZONES, WEATHER_DIR_ENV, WeatherError,
    WeatherFallbackWarning, WeatherSeries, bear_inputs, bear_location, ground_temperatures, list_climates,
    monthly_series, read_epw, resample_hourly, resolve_weather,
)

TUCSON_FILE = "USA_AZ_Tucson-Davis-Monthan.AFB.722745_TMY3.epw"
PHOENIX_FILE = "USA_AZ_Phoenix-Sky.Harbor.Intl.AP.722780_TMY3.epw"
REFERENCE_CASES = {"OfficeMedium_HotDry_Tucson_default": 3600, "OfficeMedium_HotDry_Tucson_occupied_900s": 900}


@pytest.fixture(scope="module")
def weather_dir(shared_dir: Path) -> Path:
    return shared_dir / "weather"


@pytest.fixture(scope="module")
def tucson(weather_dir: Path):
    return read_epw(weather_dir / TUCSON_FILE)


@pytest.fixture()
def no_weather_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(WEATHER_DIR_ENV, raising=False)


# --- reading ---------------------------------------------------------------------------------------

def test_read_tucson_header_and_data(tucson) -> None:
    # LOCATION,Tucson-Davis Monthan AFB,AZ,USA,TMY3,722745,32.17,-110.88,-7.0,809.0
    assert tucson.location == "Tucson-Davis Monthan AFB"
    assert (tucson.state, tucson.country, tucson.station_id) == ("AZ", "USA", "722745")
    assert (tucson.latitude, tucson.longitude, tucson.time_zone, tucson.elevation) == (32.17, -110.88, -7.0, 809.0)
    assert sorted(tucson.ground_temperatures) == [0.5, 2.0, 4.0]
    assert tucson.ground_temperatures[0.5][:3] == [12.94, 14.59, 17.79]
    assert tucson.ground_temperatures[4.0][-1] == 18.98
    data = tucson.data
    assert list(data.columns) == ["month", "day", "hour", "dry_bulb", "ghi", "dni", "dhi", "wind_direction",
                                  "wind_speed"]
    assert len(data) == 8760
    assert data.iloc[0][["month", "day", "hour", "dry_bulb", "wind_direction", "wind_speed"]].tolist() == [
        1, 1, 1, 5.6, 190.0, 6.2]  # the file's first row: 5.6 C, wind from 190 deg at 6.2 m/s
    assert data.iloc[-1][["month", "day", "hour"]].tolist() == [12, 31, 24]
    assert data["ghi"].max() == 1064.0


def _write(tmp_path: Path, lines: list[str], name: str = "broken.epw") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _replace_field(line: str, index: int, value: str) -> str:
    fields = line.split(",")
    fields[index] = value
    return ",".join(fields)


BROKEN = {
    "missing header line": (lambda ls: ls[:3] + ls[4:], "missing header line 4 'GROUND TEMPERATURES'"),
    "empty file": (lambda ls: [], "missing header line 1 'LOCATION'"),
    "short LOCATION": (lambda ls: ["LOCATION,Tucson,AZ"] + ls[1:], "LOCATION has 3 fields"),
    "bad latitude": (lambda ls: [_replace_field(ls[0], 6, "north")] + ls[1:], "latitude is not a number"),
    "ground count mismatch": (lambda ls: ls[:3] + [_replace_field(ls[3], 1, "4")] + ls[4:],
                              "GROUND TEMPERATURES declares 4 depths"),
    "sub-hourly": (lambda ls: ls[:7] + [_replace_field(ls[7], 2, "4")] + ls[8:], "4 records per hour"),
    "too few rows": (lambda ls: ls[:8 + 100], "too few data rows: 100"),
    "wrong field count": (lambda ls: ls[:20] + [ls[20] + ",1"] + ls[21:], "line 21 has 36 fields"),
    "non-numeric": (lambda ls: ls[:49] + [_replace_field(ls[49], 6, "warm")] + ls[50:],
                    "line 50: dry_bulb (field 7) is not a number: 'warm'"),
    "nan": (lambda ls: ls[:49] + [_replace_field(ls[49], 13, "nan")] + ls[50:], "line 50: ghi"),
    "missing marker": (lambda ls: ls[:29] + [_replace_field(ls[29], 6, "99.9")] + ls[30:],
                       "line 30: dry_bulb 99.9 is outside"),
    "rows out of order": (lambda ls: ls[:10] + [ls[11], ls[10]] + ls[12:], "line 11: hour 4, expected 3"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_malformed_epw_raises_naming_file_and_problem(case: str, tmp_path: Path, weather_dir: Path) -> None:
    edit, problem = BROKEN[case]
    lines = (weather_dir / TUCSON_FILE).read_text().splitlines()
    path = _write(tmp_path, edit(lines))
    with pytest.raises(WeatherError) as info:
        read_epw(path)
    message = str(info.value)
    assert "broken.epw" in message
    assert problem in message


def test_missing_file_raises(tmp_path: Path) -> None:
    with pytest.raises(WeatherError, match="nowhere.epw: cannot read"):
        read_epw(tmp_path / "nowhere.epw")


# --- BEAR's series ---------------------------------------------------------------------------------

@pytest.mark.parametrize("case", list(REFERENCE_CASES))
def test_bear_inputs_match_reference(case: str, tucson, bear_reference: dict) -> None:
    record = bear_reference[case]
    dt = REFERENCE_CASES[case]
    assert record["time_resolution"] == dt
    inputs = bear_inputs(tucson, dt, ground_temperatures(tucson, location=record["location"]))
    n = len(record["OutTemp_first"])
    assert len(inputs["T_out"]) == len(inputs["ghi"]) == len(inputs["T_ground"]) == record["len_OutTemp"]
    np.testing.assert_allclose(inputs["T_out"][:n], record["OutTemp_first"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(inputs["ghi"][:n] / inputs["ghi_max"], record["ghi_first"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(inputs["T_ground"][:n], record["GroundTemp_first"], rtol=0, atol=1e-12)
    assert inputs["ghi_max"] == 1064.0


def test_resample_hourly_grid() -> None:
    hours = np.arange(8760.0)
    assert len(resample_hourly(hours, 3600)) == 8759
    assert len(resample_hourly(hours, 900)) == 35036
    np.testing.assert_array_equal(resample_hourly(hours, 900)[:5], [0.0, 0.25, 0.5, 0.75, 1.0])
    odd = resample_hourly(hours, 5400)  # a step that does not divide an hour: still strictly below 8759 h
    assert len(odd) == 5840 and odd[-1] == 8758.5
    with pytest.raises(ValueError, match="dt"):
        resample_hourly(hours, 0)


def test_monthly_series_holds_months() -> None:
    months = list(range(1, 13))
    hourly = monthly_series(months, 3600, 8760 + 24)
    assert hourly[743] == 1 and hourly[744] == 2  # January has 744 h
    assert hourly[(31 + 28) * 24] == 3  # no leap day
    assert hourly[8759] == 12 and hourly[8760] == 1  # the year repeats
    quarter = monthly_series(months, 900, 35036)
    assert quarter[31 * 96 - 1] == 1 and quarter[31 * 96] == 2
    with pytest.raises(ValueError, match="12 finite"):
        monthly_series(months[:11], 3600, 10)


# --- climate names ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["Hot_Dry", "hot dry", "HOT-DRY", "hotdry"])
def test_bear_climate_from_weather_dir(name: str, weather_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(WEATHER_DIR_ENV, str(weather_dir))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resolved = resolve_weather(name)
    assert resolved.path == weather_dir / TUCSON_FILE
    assert (resolved.source, resolved.climate_zone) == ("bear", "2B")
    assert TUCSON_FILE in resolved.note


def test_every_bear_climate_is_in_the_shared_folder(weather_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(WEATHER_DIR_ENV, str(weather_dir))
    for name, path, note in list_climates()[:len(BEAR_CLIMATES)]:
        assert path == weather_dir / BEAR_CLIMATES[name].file, note


@pytest.mark.usefixtures("no_weather_dir")
def test_bear_climate_falls_back_to_bundled_same_zone() -> None:
    with pytest.warns(WeatherFallbackWarning, match="Phoenix"):
        resolved = resolve_weather("Hot_Dry")
    assert resolved.path == Path(weather_files["usa_az_phoenix"])
    assert (resolved.source, resolved.climate_zone) == ("fallback", "2B")
    assert resolved.note == (f"Hot_Dry: BEAR file {TUCSON_FILE} not found ({WEATHER_DIR_ENV} is not set); "
                             f"using bundled {PHOENIX_FILE} (same ASHRAE climate zone 2B)")


def test_fallback_when_weather_dir_lacks_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(WEATHER_DIR_ENV, str(tmp_path))
    with pytest.warns(WeatherFallbackWarning):
        resolved = resolve_weather("Hot_Dry")
    assert resolved.note.startswith(f"Hot_Dry: BEAR file {TUCSON_FILE} not found in {WEATHER_DIR_ENV}; ")
    assert str(tmp_path) not in resolved.note


@pytest.mark.usefixtures("no_weather_dir")
@pytest.mark.parametrize("name", ["Very_Cold", "Subarctic/Arctic", "Mixed_Marine"])
def test_climate_without_same_zone_bundled_file_fails(name: str) -> None:
    climate = BEAR_CLIMATES[name]
    with pytest.raises(WeatherError) as info:
        resolve_weather(name)
    message = str(info.value)
    assert climate.file in message and f"zone {climate.zone}" in message
    assert f"set {WEATHER_DIR_ENV}" in message
    entry = {n: (p, note) for n, p, note in list_climates()}[name]
    assert entry == (None, message)


def test_fallback_table_is_consistent() -> None:
    assert set(BUNDLED_CLIMATE_ZONES) == set(weather_files)
    bundled_zones = {zone for _, zone in BUNDLED_CLIMATE_ZONES.values()}
    for name, climate in BEAR_CLIMATES.items():
        if climate.fallback is None:
            assert climate.zone not in bundled_zones, name
        else:
            assert BUNDLED_CLIMATE_ZONES[climate.fallback][1] == climate.zone, name


@pytest.mark.parametrize("name, key", [
    ("Chicago", "usa_il_chicago"), ("phoenix", "usa_az_phoenix"), ("MIAMI", "usa_fl_miami"),
    ("Denver", "usa_co_denver"), ("Boulder", "usa_co_boulder"), ("San_Francisco", "usa_ca_san_francisco"),
    ("san francisco", "usa_ca_san_francisco"), ("las-vegas", "usa_nv_las_vegas"),
    ("Oklahoma City", "usa_ok_oklahoma"), ("oklahoma", "usa_ok_oklahoma"), ("usa_co_golden", "usa_co_golden"),
    ("Colorado Springs", "usa_co_colorado_springs"), ("Champaign", "usa_il_uiw"),
])
def test_bundled_city_names(name: str, key: str) -> None:
    resolved = resolve_weather(name)
    assert resolved.path == Path(weather_files[key])
    assert (resolved.source, resolved.climate_zone) == ("bundled", BUNDLED_CLIMATE_ZONES[key][1])


def test_paths_are_accepted(weather_dir: Path, tmp_path: Path) -> None:
    path = weather_dir / TUCSON_FILE
    assert resolve_weather(path).path == path
    assert resolve_weather(str(path)).source == "file"
    with pytest.raises(WeatherError, match="not found"):
        resolve_weather(str(tmp_path / "missing.epw"))


def test_unknown_name_lists_valid_ones() -> None:
    with pytest.raises(WeatherError) as info:
        resolve_weather("Atlantis")
    message = str(info.value)
    assert "'Atlantis'" in message
    for valid in ("Hot_Dry", "Subarctic/Arctic", "Chicago", "San_Francisco", "path of an EPW file"):
        assert valid in message


# --- ground temperatures ---------------------------------------------------------------------------

def test_ground_temperature_precedence(tucson) -> None:
    own = list(BEAR_GROUND_TEMPERATURES["Tucson"])
    assert ground_temperatures(tucson) == own  # inferred BEAR location
    assert ground_temperatures(tucson, location="El Paso") == list(BEAR_GROUND_TEMPERATURES["ElPaso"])
    user = [float(m) for m in range(12)]
    assert ground_temperatures(tucson, location="El Paso", monthly=user) == user  # monthly wins
    elsewhere = dataclasses.replace(tucson, location="Somewhere", station_id="000000")
    assert ground_temperatures(elsewhere) == tucson.ground_temperatures[0.5]  # the shallowest depth
    bare = dataclasses.replace(elsewhere, ground_temperatures={})
    with pytest.raises(WeatherError, match="no ground temperatures"):
        ground_temperatures(bare)
    assert ground_temperatures(bare, location="tucson") == own
    with pytest.raises(WeatherError, match="Albuquerque, Atlanta"):
        ground_temperatures(tucson, location="Atlantis")
    with pytest.raises(ValueError, match="12 finite"):
        ground_temperatures(tucson, monthly=user[:11])
    with pytest.raises(ValueError, match="12 finite"):
        ground_temperatures(tucson, monthly=user[:11] + [float("nan")])


@pytest.mark.parametrize("climate", list(BEAR_CLIMATES.values()), ids=list(BEAR_CLIMATES))
def test_bear_files_infer_their_location(climate, weather_dir: Path) -> None:
    assert bear_location(read_epw(weather_dir / climate.file)) == climate.city


def test_location_inference_by_name(tucson) -> None:
    denver_airport = dataclasses.replace(tucson, location="DENVER INTL AP", state="CO", station_id="725650")
    assert bear_location(denver_airport) == "Denver"
    rochester_ny = dataclasses.replace(tucson, location="Rochester Greater Rochester Intl", state="NY",
                                       station_id="725290")
    assert bear_location(rochester_ny) is None  # BEAR's Rochester is in Minnesota
    assert bear_location(read_epw(weather_files["usa_az_phoenix"])) is None


# --- continuous-time sampler -----------------------------------------------------------------------

def test_weather_series_at_hours_and_between(tucson) -> None:
    series = WeatherSeries(tucson)
    data = tucson.data
    for k in (0, 1, 12, 4000, 8759):
        sample = series.at(k * 3600.0)
        row = data.iloc[k]
        assert (sample.dry_bulb, sample.ghi, sample.dni, sample.dhi) == (row.dry_bulb, row.ghi, row.dni, row.dhi)
    for k in (11, 4000):
        quarter = series.at((k + 0.25) * 3600.0)
        a, b = data.iloc[k], data.iloc[k + 1]
        assert quarter.ghi == pytest.approx(0.75 * a.ghi + 0.25 * b.ghi, abs=1e-12)
        assert quarter.dry_bulb == pytest.approx(0.75 * a.dry_bulb + 0.25 * b.dry_bulb, abs=1e-12)
    first, last = data.iloc[0], data.iloc[-1]
    assert series.at(8759.5 * 3600).dry_bulb == pytest.approx((first.dry_bulb + last.dry_bulb) / 2, abs=1e-12)
    assert series.at(8760 * 3600.0).dry_bulb == first.dry_bulb  # wraps to the first row
    assert series.at(-3600.0).dry_bulb == last.dry_bulb
    assert type(series.at(1234.5).dry_bulb) is float


def test_weather_series_ground_and_agreement_with_bear_inputs(tucson) -> None:
    series = WeatherSeries(tucson, ground12=range(1, 13))
    day = 86400.0
    assert series.at(31 * day - 1).ground == 1 and series.at(31 * day).ground == 2
    assert series.at(365 * day - 1).ground == 12 and series.at(365 * day).ground == 1
    inputs = bear_inputs(tucson, 900, range(1, 13))
    steps = range(0, len(inputs["T_out"]), 97)
    samples = [series.at(k * 900.0) for k in steps]
    np.testing.assert_allclose([s.dry_bulb for s in samples], inputs["T_out"][steps], rtol=0, atol=1e-12)
    np.testing.assert_allclose([s.ghi for s in samples], inputs["ghi"][steps], rtol=0, atol=1e-12)
    np.testing.assert_array_equal([s.ground for s in samples], inputs["T_ground"][steps])
