"""Glass layers' angular optics against closed forms, and a year of a double pane's light against EnergyPlus's."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from bear_fmu.model.glazing import (absorptance, check_pane, family_weights, optics, relative_absorptance,
                                   simple_curves, transmittance)

CLEAR = (0.834, 0.075, 0.075)  # ASHRAE 140-2020's pane
ANGLES = np.array([0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0])


def _fresnel(n: float, aoi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r_s, r_p) of one face of glass of index n at incidence aoi (degrees), Snell and Fresnel by hand."""
    c = np.cos(np.radians(aoi))
    c_in = np.sqrt(1.0 - (np.sin(np.radians(aoi)) / n) ** 2)
    return ((c - n * c_in) / (c + n * c_in)) ** 2, ((c_in - n * c) / (c_in + n * c)) ** 2


def test_a_pane_keeps_its_normal_values_and_passes_nothing_at_grazing_incidence() -> None:
    t, r, a = optics((CLEAR,), ANGLES)
    assert (t[0], r[0], a[0, 0]) == pytest.approx((0.834, 0.075, 1 - 0.834 - 0.075), abs=1e-12)
    assert np.all(np.diff(t) < 0) and np.all(np.diff(r) > 0)
    assert transmittance((CLEAR,), 89.99) < 1e-3 and transmittance((CLEAR,), 90.0) == pytest.approx(0.0, abs=1e-12)


def test_clear_glass_follows_fresnel_where_it_absorbs_nothing() -> None:
    """A pane that absorbs nothing: each polarisation passes (1 - r) / (1 + r) of its face reflectance r."""
    n = 1.5
    r0 = ((n - 1) / (n + 1)) ** 2
    pane = ((1 - r0) / (1 + r0), 2 * r0 / (1 + r0), 2 * r0 / (1 + r0))
    r_s, r_p = _fresnel(n, ANGLES[:-1])
    expected = 0.5 * ((1 - r_s) / (1 + r_s) + (1 - r_p) / (1 + r_p))
    assert transmittance((pane,), ANGLES[:-1]) == pytest.approx(expected, rel=1e-9)
    assert absorptance((pane,), ANGLES) == pytest.approx(0.0, abs=1e-12)


def test_layers_conserve_light_and_combine_with_their_inter_reflections() -> None:
    """Three unlike layers (a coated one among them): T + R + the absorptances = 1 at every angle; two panes: the
    closed form T1 T2 / (1 - R1 R2) and the outer pane absorbing its own share plus what the inner one reflects."""
    layers = ((0.80, 0.075, 0.075), CLEAR, (0.45, 0.30, 0.12))
    t, r, a = optics(layers, ANGLES)
    assert t + r + a.sum(axis=0) == pytest.approx(np.ones_like(ANGLES), abs=1e-12)
    one_t, one_r, one_a = optics((CLEAR,), ANGLES)
    bounce = 1 - one_r ** 2
    two_t, _, two_a = optics((CLEAR, CLEAR), ANGLES)
    assert two_t == pytest.approx(one_t ** 2 / bounce, rel=1e-12)
    assert two_a[0] == pytest.approx(one_a[0] * (1 + one_r * one_t / bounce), rel=1e-12)
    assert two_a[1] == pytest.approx(one_a[0] * one_t / bounce, rel=1e-12)
    # The absorbed share grows with the path through the glass before reflection takes over.
    relative = relative_absorptance((CLEAR, CLEAR), ANGLES)
    assert relative[0] == pytest.approx(1.0) and relative[4] > 1.1 > relative[6]


def test_a_glass_layer_out_of_bounds_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="window 'W1'.*R front = 0.3"):
        check_pane((0.8, 0.3, 0.1), "window 'W1'")


def _year_of_window_light(shared_dir: Path, tmp_path: Path, simple: tuple[float, float] | None = None
                          ) -> tuple[dict[str, float], dict[str, float], tuple]:
    """(ours, EnergyPlus's) year of beam and diffuse light the windows of ASHRAE 140's 600FF in Denver transmit
    and their panes absorb (MWh), and the windows; simple: (U, SHGC) of a simple glazing system for its glazing."""
    from bear_fmu.energyplus.envelope import load_envelope_building
    from bear_fmu.energyplus.runner import run_energyplus
    from bear_fmu.model.envelope import ABSORBED, EnvelopeData, window_group
    from bear_fmu.model.gains import SolarGeometry
    from bear_fmu.weather import read_epw

    epw = shared_dir / "weather" / "725650TYCST.epw"
    names = {"beam": "Surface Window Transmitted Beam Solar Radiation Energy",
             "diffuse": "Surface Window Transmitted Diffuse Solar Radiation Energy",
             "absorbed": "Surface Window Total Glazing Layers Absorbed Solar Radiation Energy"}
    model = json.loads((Path(__file__).resolve().parents[1] / "validation" / "ashrae140" / "models"
                        / "600FF.epJSON").read_text())
    if simple is not None:
        model["WindowMaterial:SimpleGlazingSystem"] = {"SIMPLE": {"u_factor": simple[0],
                                                                  "solar_heat_gain_coefficient": simple[1]}}
        for construction in model["Construction"].values():
            if construction["outside_layer"] == "GLASS":
                for layer in [k for k in construction if k.startswith("layer_")]:
                    del construction[layer]
                construction["outside_layer"] = "SIMPLE"
    source = tmp_path / "600FF.epJSON"
    source.write_text(json.dumps(model))
    run = dict(model, **{"Output:Variable": {v: {"key_value": "*", "variable_name": v, "reporting_frequency": "Hourly"}
                                             for v in names.values()}})
    (tmp_path / "run.epJSON").write_text(json.dumps(run))
    out = run_energyplus(tmp_path / "run.epJSON", epw, tmp_path / "run", progress=False)
    with sqlite3.connect(out / "eplusout.sql") as db:
        theirs = {part: db.execute(
            "select sum(r.Value) from ReportData r join ReportDataDictionary d on r.ReportDataDictionaryIndex = "
            "d.ReportDataDictionaryIndex where d.Name = ?", (name,)).fetchone()[0] / 3.6e9
            for part, name in names.items()}

    spec = load_envelope_building(str(source), str(epw), progress=False)
    envelope = EnvelopeData.from_dict(spec.extra["envelope"])
    solar = SolarGeometry.from_dict(spec.extra["solar"])
    weather = read_epw(epw).data
    dni, dhi, ghi = (weather[k].to_numpy()[:8760] for k in ("dni", "dhi", "ghi"))
    keys = list(solar.window_keys)
    ours = {"beam": 0.0, "diffuse": 0.0, "absorbed": 0.0}
    for w in envelope.windows:
        g, a = keys.index(window_group(w)), keys.index(window_group(w, ABSORBED))
        ours["beam"] += w.area * w.transmittance * (solar.window_beam[:, g] @ dni) / 1e6
        ours["diffuse"] += w.area * w.transmittance * (
            solar.window_sky[:, g] @ dhi + solar.window_ground[g] * ghi.sum()) / 1e6
        ours["absorbed"] += w.area * absorptance(w.glass, 0.0, w.simple or None).sum() * (
            solar.window_beam[:, a] @ dni + solar.window_sky[:, a] @ dhi + solar.window_ground[a] * ghi.sum()) / 1e6
    return ours, theirs, envelope.windows


def test_a_year_of_light_through_a_double_pane_matches_energyplus(shared_dir: Path, tmp_path: Path) -> None:
    """ASHRAE 140's 600FF in Denver: the year's beam and diffuse light transmitted by its two south windows and
    what their panes absorb, by the panes' own angular optics (the model's WindowMaterial:Glazing), against
    EnergyPlus's, within 2 % (measured: beam +0.3 %, diffuse -1.1 %, absorbed -0.2 %; pvlib's clear-glass
    transmittance, which the windows took before, gave 7 and 4 % more than EnergyPlus's)."""
    ours, theirs, windows = _year_of_window_light(shared_dir, tmp_path)
    assert len(windows) == 2 and all(w.glass == (CLEAR, CLEAR) and not w.simple for w in windows)
    for part in ("beam", "diffuse", "absorbed"):
        assert ours[part] == pytest.approx(theirs[part], rel=0.02), part


def test_the_simple_window_model_picks_its_families_by_u_and_shgc() -> None:
    """The simple window model's regions: a low-U low-SHGC window is family J, a middle-U one of SHGC 0.38 the
    blend of F, G, H and I, a single pane of high SHGC family A; between regions, the blend is linear (half J,
    half E at SHGC 0.40 below U 1.42; half way across the upper U border, half of each side's curve)."""
    assert _nonzero(family_weights(1.0, 0.2)) == pytest.approx({"J": 1.0})
    assert _nonzero(family_weights(2.044, 0.38)) == pytest.approx({"F": 0.25, "G": 0.25, "H": 0.25, "I": 0.25})
    assert _nonzero(family_weights(5.8, 0.8)) == pytest.approx({"A": 1.0})
    assert _nonzero(family_weights(1.0, 0.40)) == pytest.approx({"J": 0.5, "E": 0.5})
    assert _nonzero(family_weights((3.4068 + 4.5424) / 2, 0.7)) == pytest.approx({"E": 0.5, "A": 0.5})
    for u, shgc in ((1.0, 0.2), (2.044, 0.38), (3.9, 0.62), (5.8, 0.8)):
        assert sum(family_weights(u, shgc).values()) == pytest.approx(1.0)
        t, r = simple_curves((u, shgc), np.cos(np.radians(ANGLES)))
        assert (t[0], r[0]) == (1.0, 0.0)
        assert t[-1] < t[3] and r[-1] > r[3]  # 85 degrees against 45
        assert simple_curves((u, shgc), np.array(0.0))[0] == pytest.approx(0.0, abs=1e-12)


def _nonzero(weights: dict[str, float]) -> dict[str, float]:
    return {k: v for k, v in weights.items() if abs(v) > 1e-12}


def test_a_year_of_light_through_a_simple_glazing_system_matches_energyplus(shared_dir: Path, tmp_path: Path) -> None:
    """600FF's windows as a simple glazing system (U 2.04 W/m2K, SHGC 0.38: the ASHRAE 90.1 prototypes' office
    window): EnergyPlus's one equivalent layer with the simple window model's angular curves, against
    EnergyPlus's year of transmitted beam and diffuse light and of the light the layer absorbs, within 2 %
    (measured: beam +0.7 %, diffuse -0.7 %, absorbed -0.3 %; two clear panes' Fresnel curve, which such windows
    took before, gave 13.0 and 8.7 % more beam and diffuse)."""
    ours, theirs, windows = _year_of_window_light(shared_dir, tmp_path, simple=(2.0441736, 0.38))
    assert all(w.simple == (2.0441736, 0.38) and len(w.glass) == 1 for w in windows)
    for part in ("beam", "diffuse", "absorbed"):
        assert ours[part] == pytest.approx(theirs[part], rel=0.02), part


def test_the_light_a_window_lets_in_reaches_the_faces_as_in_energyplus(shared_dir: Path, tmp_path: Path) -> None:
    """ASHRAE 140's 900FF in Denver: of a year of the light its south windows let in (EnergyPlus's own beam and
    diffuse), each inside face absorbs what EnergyPlus's faces absorb ("Surface Inside Face Solar Radiation Heat
    Gain") within 6 % (measured: 0.1 to 4.9 %), the south wall beside the windows too, which their diffuse light
    does not reach first, and the box all of it within 1 % (EnergyPlus's windows let 3.6 % of it out again; with
    the windows' diffuse light spread over the faces by area, as before, 5.8 %, the south wall taking 60 % more
    than EnergyPlus's and the roof 10 % less)."""
    from bear_fmu.energyplus.envelope import load_envelope_building
    from bear_fmu.energyplus.runner import run_energyplus
    from bear_fmu.model import BuildingModel, ModelSettings
    from bear_fmu.model.envelope import EnvelopeData, merge_windows, window_group

    epw = shared_dir / "weather" / "725650TYCST.epw"
    source = Path(__file__).resolve().parents[1] / "validation" / "ashrae140" / "models" / "900FF.epJSON"
    names = ("Surface Window Transmitted Beam Solar Radiation Energy",
             "Surface Window Transmitted Diffuse Solar Radiation Energy",
             "Surface Inside Face Solar Radiation Heat Gain Energy")
    model = json.loads(source.read_text())
    model["Output:Variable"] = {v: {"key_value": "*", "variable_name": v, "reporting_frequency": "Hourly"}
                                for v in names}
    (tmp_path / "run.epJSON").write_text(json.dumps(model))
    out = run_energyplus(tmp_path / "run.epJSON", epw, tmp_path / "run", progress=False)
    with sqlite3.connect(out / "eplusout.sql") as db:
        totals = {(name, key.upper()): value / 3.6e6 for name, key, value in db.execute(
            "select d.Name, d.KeyValue, sum(r.Value) from ReportData r join ReportDataDictionary d on "
            "r.ReportDataDictionaryIndex = d.ReportDataDictionaryIndex join Time t on r.TimeIndex = t.TimeIndex "
            "where (t.WarmupFlag is null or t.WarmupFlag = 0) group by d.Name, d.KeyValue")}
    beam, diffuse = (sum(v for (name, _), v in totals.items() if name == part) for part in names[:2])
    theirs = {key: v for (name, key), v in totals.items() if name == names[2]}

    spec = load_envelope_building(str(source), str(epw), progress=False)
    envelope = BuildingModel(spec, ModelSettings(physics="envelope")).envelope
    (window,) = merge_windows(EnvelopeData.from_dict(spec.extra["envelope"]).windows)  # the two, one group
    g = list(envelope.window_groups).index(window_group(window))
    through = window.area * window.transmittance  # the maps' light per W/m2 outside: area times transmittance
    absorbed = (beam * envelope.solar.window_beam[:, g] + diffuse * envelope.solar.window_diffuse[:, g]) / through
    node_of = envelope.net.node_index
    ours = {key: sum(absorbed[i] for label, i in node_of.items() if f":{key}:in[" in label) for key in theirs}
    assert set(theirs) == {"ZONE FLOOR", "ZONE ROOF", "ZONE NORTH WALL", "ZONE EAST WALL", "ZONE WEST WALL",
                           "ZONE SOUTH WALL"}
    for key in theirs:
        assert ours[key] == pytest.approx(theirs[key], rel=0.06), key
    assert sum(ours.values()) == pytest.approx(sum(theirs.values()), rel=0.01)
