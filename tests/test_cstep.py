"""The C step (bear_fmu/native/bear_step.c) against the numpy step it mirrors, scipy's exponential and BEAR."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from bear_fmu.model import BuildingModel, ModelSettings, Step
from bear_fmu.model.envelope import SOLAR_KEY
from bear_fmu.model.stepvector import BLOCKS
from bear_fmu.native import CStep, c_library, stepper
from bear_fmu.native.block import model_block, model_entries, pack, unpack
from bear_fmu.native.cstep import CKernel
from envelope_cases import two_zone_spec
from reference_cases import GOLDEN_CASES, TUCSON_GHI_MAX, TUCSON_TZ, reference_settings, reference_spec

NATIVE = Path(__file__).resolve().parents[1] / "bear_fmu" / "native"
DRIVER = Path(__file__).resolve().parent / "c_step" / "drive_step.c"
PARITY_BUILDINGS = ("OfficeSmall", "OfficeMedium", "RetailStandalone", "SchoolPrimary", "Warehouse", "ApartmentMidRise")
CITY = "Chicago"
YEAR_H = 8760
PER_STEP_RTOL = 1e-12  # one C step from the numpy step's state, against that numpy step
TRAJECTORY_RTOL = 1e-9  # the two run freely for a year: round-off may grow through the films' cube roots

pytestmark = pytest.mark.skipif(c_library() is None, reason="the C step was not built with this install")


def _weather(t: np.ndarray | float) -> tuple:
    """A synthetic weather (degC, W/m2) at t s: a day's swing of 24 K and a sun of 600 W/m2; tests/c_step's."""
    day = np.sin(2.0 * np.pi * np.asarray(t) / 86400.0)
    sun = np.maximum(day, 0.0)
    return 10.0 + 12.0 * day, 12.0, 600.0 * sun, 500.0 * sun, 120.0 * sun


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def epw():
    """Chicago's weather file, read once."""
    from bear_fmu.weather import read_epw, resolve_weather

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_epw(resolve_weather(CITY).path)


@pytest.fixture(scope="module")
def specs():
    """Building -> its envelope spec for Chicago (one EnergyPlus year each, then the user cache)."""
    from bear_fmu.energyplus.envelope import load_envelope_building

    cache: dict = {}

    def get(name: str):
        if name not in cache:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cache[name] = load_envelope_building(name, CITY, progress=False)
        return cache[name]

    return get


def test_the_c_blocks_are_the_layouts_blocks():
    """bear_step.h's enum of z's blocks is stepvector.BLOCKS, in order."""
    header = (NATIVE / "bear_step.h").read_text()
    body = re.search(r"enum bear_block \{(.*?)\};", header, re.S).group(1)
    names = [n.lower() for n in re.findall(r"BEAR_BLOCK_(\w+)", body)]
    assert names == [name for name, _, _ in BLOCKS]


@pytest.mark.parametrize("physics", ["envelope", "paper", "classic"])
@pytest.mark.parametrize("building", PARITY_BUILDINGS)
def test_c_step_equals_numpy_step_over_a_year(specs, epw, building, physics):
    """A year hourly and a year at 900 s with the real weather and a varying HVAC heat: every C step from the
    numpy trajectory's state equals the numpy step to 1e-12 (relative), the free-running pair to 1e-9."""
    model = BuildingModel(specs(building), ModelSettings(physics=physics), time_zone=epw.time_zone)
    rows = epw.data[["dry_bulb", "ghi", "dni", "dhi"]].to_numpy(float)
    m = model.n_zones
    hvac = 2000.0 * np.sin(np.arange(m) + 1.0)
    for dt in (3600.0, 900.0):
        c_step, np_step = stepper(model, dt, "c"), model.stepper(dt)
        assert isinstance(c_step, CStep)
        x = model.state_from_zones(21.0)
        free = x.copy()
        worst = 0.0
        for k in range(int(YEAR_H * 3600.0 / dt)):
            t = k * dt
            t_out, ghi, dni, dhi = rows[int(t // 3600.0) % YEAR_H]
            q = hvac * np.cos(2.0 * np.pi * t / 86400.0)
            args = (t_out, 10.0, ghi, dni, dhi, q)
            one = c_step.step(t, x, *args)
            x = np_step.step(t, x, *args)
            worst = max(worst, _relative(one, x))
            c_step.step(t, free, *args, out=free)
        assert worst <= PER_STEP_RTOL, f"{building} {physics} at {dt:g} s: one step differs by {worst:.3g}"
        assert _relative(free, x) <= TRAJECTORY_RTOL


@pytest.mark.parametrize("case", GOLDEN_CASES)
def test_classic_through_the_c_step_reproduces_bear(bear_reference, case):
    """Every golden record of the original BEAR: A_d and B_d (the C step's own discretisation) to 1e-9 and the
    trajectories to 1e-6."""
    record = bear_reference[case]
    model = BuildingModel(reference_spec(record), reference_settings(record), time_zone=TUCSON_TZ)
    dt = model.settings.dt
    step = stepper(model, dt, "c")
    n, m = model.n_states, model.n_zones
    held = step.kernel.transition(dt, n, model.layout.size)  # the block's F for dt (numpy's)
    own = CKernel(model_block(model, ())).transition(dt, n, model.layout.size)  # no F held: computed in C
    np.testing.assert_allclose(own, held, rtol=0, atol=1e-12 * np.abs(held).max())
    np.testing.assert_allclose(own[:, :n], np.array(record["A_d"]), rtol=1e-9, atol=0)
    heat = own[:, n + 4:]
    scale = model.ac_map * model.settings.max_power
    bear_columns = np.column_stack([own[:, n + 3], own[:, n + 1], own[:, n], heat * scale,
                                    own[:, n + 2] * TUCSON_GHI_MAX])
    np.testing.assert_allclose(bear_columns, np.array(record["B_d"]), rtol=1e-9, atol=1e-300)
    target = float(record["target"][0])
    x = np.full(m, target)
    observations = np.array(record["observations"])
    for k, action in enumerate(np.array(record["actions"])):
        x = step.step(k * dt, x, record["OutTemp_first"][k], record["GroundTemp_first"][k],
                      record["ghi_first"][k] * TUCSON_GHI_MAX, q_air=action * scale,
                      activity=record["Occupancy_first"][k])
        np.testing.assert_allclose(x, observations[k + 1, :m], rtol=0, atol=1e-6)


def _models(specs):
    """Small models of each physics and path: the synthetic envelope building, OfficeSmall envelope, paper and
    classic with nominal occupants (whose A is not symmetric)."""
    occupied = ModelSettings(physics="paper", full_occ=tuple(float(i % 3) for i in range(6)))
    return {
        "two-zone envelope": BuildingModel(two_zone_spec(), ModelSettings(physics="envelope")),
        "OfficeSmall envelope": BuildingModel(specs("OfficeSmall"), ModelSettings(physics="envelope")),
        "OfficeSmall paper, occupied": BuildingModel(specs("OfficeSmall"), occupied),
        "OfficeSmall classic": BuildingModel(specs("OfficeSmall"), ModelSettings(physics="classic"), time_zone=-6.0),
    }


@pytest.mark.parametrize("dt", [1.0, 60.0, 900.0, 1234.5, 3600.0, 86400.0 * 7])
def test_a_new_step_size_in_c_equals_scipys_exponential(specs, dt):
    """F for a size the block does not hold, computed in C (modal, and the Pade exponential where the modal
    decomposition is taken away), equals the numpy step's, which is scipy's expm, to 1e-12."""
    for name, model in _models(specs).items():
        want = Step(model, model.discrete(dt)).F
        entries = model_entries(model, (3600.0,))
        for label, block in (("modal", pack(entries)),
                             ("pade", pack({k: v for k, v in entries.items() if not k.startswith("modal_")}))):
            if label == "modal" and "modal_lambda" not in entries:
                continue
            got = CKernel(block).transition(dt, model.n_states, model.layout.size)
            scale = np.abs(want).max()
            assert np.abs(got - want).max() <= 1e-12 * scale, f"{name}, {label}, {dt:g} s"


def test_the_envelope_decomposition_is_modal(specs):
    """Envelope networks (A = C^-1 G, G symmetric) always carry their modal decomposition: any step size is
    one product away, never a Pade exponential of the augmented matrix."""
    for name in ("OfficeSmall", "OfficeMedium"):
        model = BuildingModel(specs(name), ModelSettings(physics="envelope"))
        assert "modal_lambda" in model_entries(model, ())


def test_batch_equals_single_steps(specs):
    """A batch of copies at their own times, weather, heat and occupants equals one copy at a time."""
    rng = np.random.default_rng(4)
    for name, model in _models(specs).items():
        step = stepper(model, 900.0, "c")
        n, m, copies = model.n_states, model.n_zones, 5
        X = rng.uniform(10.0, 35.0, (copies, n))
        t = np.array([0.0, 3600.0 * 9.5, 3600.0 * 13.2, 86400.0 * 200, 86400.0 * 364 + 1800.0])
        t_out, _, ghi, dni, dhi = _weather(t)
        q = rng.uniform(-2000.0, 2000.0, (copies, m))
        occ = rng.uniform(0.0, 4.0, (copies, m))
        for occupants in (None, occ):
            batch = step.step(t, X, t_out, 12.0, ghi, dni, dhi, q, 110.0, occupants)
            numpy_batch = model.stepper(900.0).step(t, X, t_out, 12.0, ghi, dni, dhi, q, 110.0, occupants)
            for i in range(copies):
                one = step.step(t[i], X[i], t_out[i], 12.0, ghi[i], dni[i], dhi[i], q[i], 110.0,
                                None if occupants is None else occupants[i])
                np.testing.assert_array_equal(batch[i], one)
            assert _relative(batch, numpy_batch) <= PER_STEP_RTOL, name


def test_a_large_batch_steps_in_shares_over_threads_as_in_one(monkeypatch):
    """A batch of 101 copies stepped in three shares (one bear_model a thread; a thread's work set to 30
    copies': 34, 33, 34 copies) equals the same batch in one share bit for bit, in place too, and the numpy step
    to round-off; a failing step's reason is raised from the shares as from one."""
    from bear_fmu.native import cstep

    model = BuildingModel(two_zone_spec(), ModelSettings(physics="envelope"))
    rng = np.random.default_rng(11)
    copies = 101
    X = rng.uniform(10.0, 35.0, (copies, model.n_states))
    t = rng.uniform(0.0, 365 * 86400.0, copies)
    t_out, _, ghi, dni, dhi = _weather(t)
    q = rng.uniform(-2000.0, 2000.0, (copies, model.n_zones))

    def run(threads: str, x: np.ndarray, out=None, dt: float = 900.0) -> np.ndarray:
        monkeypatch.setenv("OMP_NUM_THREADS", threads)
        monkeypatch.setattr(cstep, "MIN_WORK_PER_THREAD", 30 * 2 * model.n_states ** 2)
        return step.kernel.step(dt, model.n_zones, t, x, t_out, 12.0, ghi, dni, dhi, q, 110.0, None, True, True,
                                out)

    step = stepper(model, 900.0, "c")
    one = run("1", X)
    shared = run("3", X)
    assert [count for _, _, count in step.kernel._shares(copies, model.n_states)] == [34, 33, 34]
    np.testing.assert_array_equal(shared, one)
    in_place = X.copy()
    run("3", in_place, out=in_place)
    np.testing.assert_array_equal(in_place, one)
    np.testing.assert_allclose(one, model.stepper(900.0).step(t, X, t_out, 12.0, ghi, dni, dhi, q, 110.0),
                               rtol=PER_STEP_RTOL, atol=0)
    with pytest.raises(ValueError, match="positive finite"):
        run("3", X, dt=-1.0)


def test_the_occupants_heat_in_c_is_the_gains(specs):
    """The scheduled occupants' heat the env observes, in C, equals the envelope gains' (numpy) at any hour."""
    model = BuildingModel(specs("OfficeSmall"), ModelSettings(physics="envelope"))
    step = stepper(model, 3600.0, "c")
    rng = np.random.default_rng(9)
    for t in rng.uniform(0.0, 2 * 365 * 86400.0, 200):
        t_air = rng.uniform(-5.0, 45.0, model.n_zones)
        np.testing.assert_allclose(step.people_heat(t, t_air), model.gains.people_heat(t, t_air), rtol=1e-14,
                                   atol=1e-12)
    paper = BuildingModel(specs("OfficeSmall"), ModelSettings(physics="paper"))
    assert not stepper(paper, 3600.0, "c").people_heat(0.0, np.full(paper.n_zones, 20.0)).any()


def test_bad_blocks_and_steps_are_refused_with_a_reason():
    model = BuildingModel(two_zone_spec(), ModelSettings(physics="envelope"))
    entries = model_entries(model)
    with pytest.raises(ValueError, match="lacks entry 'H_data'"):
        CKernel(pack({k: v for k, v in entries.items() if k != "H_data"}))
    with pytest.raises(ValueError, match="air balance column 99999 out of range"):
        CKernel(pack({**entries, "H_indices": np.full_like(entries["H_indices"], 99999)}))
    with pytest.raises(ValueError, match="'spread' is float64 3x3"):
        CKernel(pack({**entries, "spread": np.eye(3)}))
    block = bytearray(model_block(model))
    block[8] = 9  # version
    with pytest.raises(ValueError, match="version 9"):
        CKernel(bytes(block))
    with pytest.raises(ValueError, match="not a bear-fmu data block"):
        CKernel(b"\0" * 64)
    step = stepper(model, 3600.0, "c")
    x = model.state_from_zones(20.0)
    for dt in (0.0, -5.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="positive finite"):
            step.kernel.transition(dt, model.n_states, model.layout.size)
    assert unpack(model_block(model))["dims"].tolist()[:3] == [model.n_states, model.n_zones, model.layout.size]
    spec = two_zone_spec()
    no_sun = BuildingModel(dataclasses.replace(spec, extra={k: v for k, v in spec.extra.items() if k != SOLAR_KEY}),
                           ModelSettings(physics="envelope"))
    with pytest.raises(ValueError, match="no solar geometry"):
        stepper(no_sun, 3600.0, "c").step(0.0, x, 10.0, 12.0, 100.0, 0.0, 0.0)


def test_the_numpy_fallback_warns_where_the_c_step_is_missing(monkeypatch):
    import bear_fmu.native.cstep as cstep

    model = BuildingModel(two_zone_spec(), ModelSettings(physics="envelope"))
    monkeypatch.setattr(cstep, "c_library", lambda: None)
    monkeypatch.setattr(cstep, "_warned", False)
    with pytest.warns(RuntimeWarning, match="C step was not built"):
        step = cstep.stepper(model, 3600.0)
    assert type(step) is Step
    with pytest.raises(RuntimeError, match="not built"):
        cstep.stepper(model, 3600.0, "c")


def _compile(tmp_path: Path, flags: list[str], driver: Path = DRIVER,
             sources: tuple[str, ...] = ("bear_step.c",)) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp_path / driver.stem
    command = [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", *flags, f"-I{NATIVE}", str(driver),
               *(str(NATIVE / name) for name in sources), "-o", str(exe), "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return exe


def _driven(model: BuildingModel, steps: int, dt: float, new_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """What drive_step.c computes, with the numpy step: the states, then the ideal controller's heat."""
    m, n = model.n_zones, model.n_states
    q = 100.0 * np.arange(1, m + 1)
    x = np.full(n, 21.0)
    step = model.stepper(dt)
    for k in range(steps):
        t_out, t_g, ghi, dni, dhi = _weather(k * dt)
        x = step.step(k * dt, x, t_out, t_g, ghi, dni, dhi, q, 120.0)
    X = np.vstack([x, x + 1.0])
    t = np.array([steps * dt, steps * dt + 1800.0])
    t_out, t_g, ghi, dni, dhi = _weather(t)
    X = step.step(t, X, t_out, t_g, ghi, dni, dhi, np.vstack([q, q]), np.array([120.0, 110.0]))
    w = [v if np.ndim(v) == 0 else v[0] for v in (t_out, t_g, ghi, dni, dhi)]
    X[0] = model.stepper(new_dt).step(t[0], X[0], *w, None, 120.0, q, True, False)
    return X.ravel(), _ideal_heat(model, steps, dt, q)


def _ideal_heat(model: BuildingModel, steps: int, dt: float, q_other: np.ndarray) -> np.ndarray:
    """The ideal controller's heat of drive_step.c, by the numpy reference loop (validation.compare's)."""
    from bear_fmu.validation.compare import _band_heat

    m = model.n_zones
    step = model.stepper(dt)
    x = np.full(model.n_states, 21.0)
    heat = np.zeros((steps, m))
    for k in range(steps):
        free, response = step.response(k * dt, x, *_weather(k * dt), q_other, 120.0, air_rows=True)
        if k % 2 == 0:
            heat[k] = _band_heat(free[:m], response, np.ones(m, dtype=bool), 20.0, 24.0)
        x = step.step(k * dt, x, *_weather(k * dt), q_other + heat[k], 120.0) if heat[k].any() else free
    return heat


@pytest.mark.parametrize("sanitizer", ["address,undefined", "valgrind"])
def test_the_c_step_is_clean_under_a_sanitizer_and_valgrind(tmp_path, specs, sanitizer):
    """The step alone (tests/c_step/drive_step.c), built with AddressSanitizer and UBSan or run under valgrind,
    on the envelope (held, modal and batch steps, the ideal controller) and on paper without its modal
    decomposition (Pade): no fault, and the numpy step's numbers."""
    exe, prefix = _sanitized(tmp_path, sanitizer)
    occupied = ModelSettings(physics="paper", full_occ=tuple(float(i % 3) for i in range(6)))
    cases = [(BuildingModel(specs("OfficeSmall"), ModelSettings(physics="envelope")), True),
             (BuildingModel(specs("OfficeSmall"), occupied), False)]
    for model, modal in cases:
        entries = model_entries(model, (900.0,))
        if not modal:
            entries = {k: v for k, v in entries.items() if not k.startswith("modal_")}
        path, rows = tmp_path / "block.bin", tmp_path / "rows.txt"
        path.write_bytes(pack(entries))
        response = model.stepper(900.0).response_rows
        np.savetxt(rows, np.concatenate([[response.shape[1]], response.T.ravel()]), fmt="%.17g")
        result = subprocess.run([*prefix, str(exe), str(path), "48", "900", "1234.5", str(rows)], capture_output=True,
                                text=True, env={"PATH": "/usr/bin:/bin", "ASAN_OPTIONS": "detect_leaks=1"})
        assert result.returncode == 0, result.stderr[-3000:]
        got = np.array([float(v) for v in result.stdout.split()])
        want, heat = _driven(model, 48, 900.0, 1234.5)
        assert _relative(got[:len(want)], want) <= 1e-11, sys.platform
        assert _relative(got[len(want):], heat.ravel()) <= 1e-11 and (heat > 0).any()


def test_the_baseline_build_gives_the_run_time_choice_s_numbers(tmp_path, specs):
    """The step built for x86-64's baseline alone (-DBEAR_BASELINE_ONLY) prints what the default build prints, to
    the last digit, on the envelope's held, modal and batch steps and its ideal controller: the AVX2 loops chosen
    at run time (where the processor has them) are the same operations in the same order. Where the processor
    lacks AVX2 or the compiler is not GCC or Clang on x86-64 both builds are the baseline."""
    model = BuildingModel(specs("OfficeSmall"), ModelSettings(physics="envelope"))
    path, rows = tmp_path / "block.bin", tmp_path / "rows.txt"
    path.write_bytes(pack(model_entries(model, (900.0,))))
    response = model.stepper(900.0).response_rows
    np.savetxt(rows, np.concatenate([[response.shape[1]], response.T.ravel()]), fmt="%.17g")
    printed = []
    for flags, name in ((["-O3"], "default"), (["-O3", "-DBEAR_BASELINE_ONLY"], "baseline")):
        folder = tmp_path / name
        folder.mkdir()
        exe = _compile(folder, flags)
        result = subprocess.run([str(exe), str(path), "48", "900", "1234.5", str(rows)], capture_output=True,
                                text=True, check=True)
        printed.append(result.stdout)
    assert printed[0] == printed[1] and len(printed[0].split()) > model.n_states


def _sanitized(tmp_path: Path, sanitizer: str, driver: Path = DRIVER,
               sources: tuple[str, ...] = ("bear_step.c",)) -> tuple[Path, list[str]]:
    """A driver built for AddressSanitizer and UBSan, or for valgrind, and the command prefix that runs it."""
    if sanitizer == "valgrind":
        if shutil.which("valgrind") is None:
            pytest.skip("valgrind is not installed")
        return _compile(tmp_path, ["-O1", "-g"], driver, sources), \
            ["valgrind", "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite", "-q"]
    return _compile(tmp_path, [f"-fsanitize={sanitizer}", "-fno-omit-frame-pointer", "-g"], driver, sources), []


def _env_driven(model: BuildingModel, steps: int, dt: float, occupants: int, classic: bool) -> np.ndarray:
    """What drive_env.c prints, by BuildingTask's arithmetic in numpy over the numpy step."""
    from bear_fmu.model.occupancy import sensible_heat, sensible_heat_nonlinear

    m, zones = model.n_zones, np.arange(model.n_zones)
    ac_map = np.where(zones % 3 == 2, 0.0, 1.0)
    q_scale, weights, width = 1000.0 * ac_map, zones % 2 + 1.0, 2 * model.n_zones + 3
    step, x, printed = model.stepper(dt), np.full(model.n_states, 21.0), []
    for k in range(steps):
        action = 1.5 * np.sin(k + zones)
        command = np.clip(action, -1.0, 1.0) * ac_map
        x_next = step.step(k * dt, x, *_weather(k * dt), command * q_scale, 120.0)
        error = (x_next[:m] - 22.0) * ac_map
        summary = [np.linalg.norm(command), np.linalg.norm(error),
                   dt * np.minimum(np.abs(action), 1.0) @ q_scale, float(np.any(np.abs(action) > 1.0))]
        j, t_occupants = (k, x[:m]) if classic else (k + 1, x_next[:m])
        obs = j + np.arange(width) / 1000.0
        obs[:m] = x_next[:m]
        if occupants == 1:
            obs[m + 3:] = model.gains.people_heat(j * dt, t_occupants)
        elif occupants:
            heat = sensible_heat if occupants == 2 else sensible_heat_nonlinear
            obs[m + 3:] = heat(120.0, t_occupants.mean()) * weights
        printed += [command, command * q_scale, error, summary, obs]
        x = x_next
    return np.concatenate(printed)


@pytest.mark.parametrize("sanitizer", ["address,undefined", "valgrind"])
def test_the_env_step_in_c_is_clean_under_a_sanitizer_and_valgrind(tmp_path, specs, sanitizer):
    """The env's step alone (tests/c_step/drive_env.c over env_step.c and bear_step.c), built with AddressSanitizer
    and UBSan or run under valgrind, with scheduled occupants (envelope), the sensible polynomial and BEAR's lagged
    observation (paper): no fault, and BuildingTask's numbers in numpy over the numpy step."""
    exe, prefix = _sanitized(tmp_path, sanitizer, DRIVER.parent / "drive_env.c", ("bear_step.c", "env_step.c"))
    occupied = ModelSettings(physics="paper", full_occ=tuple(float(i % 3) for i in range(6)))
    cases = [(BuildingModel(specs("OfficeSmall"), ModelSettings(physics="envelope")), 1, False),
             (BuildingModel(specs("OfficeSmall"), occupied), 2, False),
             (BuildingModel(specs("OfficeSmall"), occupied), 3, True)]
    for model, occupants, classic in cases:
        path = tmp_path / "block.bin"
        path.write_bytes(pack(model_entries(model, (900.0,))))
        result = subprocess.run([*prefix, str(exe), str(path), "30", "900", str(occupants), str(int(classic))],
                                capture_output=True, text=True,
                                env={"PATH": "/usr/bin:/bin", "ASAN_OPTIONS": "detect_leaks=1"})
        assert result.returncode == 0, result.stderr[-3000:]
        got = np.array([float(v) for v in result.stdout.split()])
        want = _env_driven(model, 30, 900.0, occupants, classic)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("dt", [3600.0, 1234.5])
def test_the_first_order_hold_in_c_equals_the_numpy_step(specs, dt):
    """bear_step_ramp (the weather ramping over the step) equals `Step.step(..., end=...)` to 1e-12 over a day's
    hours, with the block's held size (3600 s) and another, modally and by the Pade exponential."""
    for name, model in _models(specs).items():
        want_step = model.stepper(dt, ramp=True)
        entries = model_entries(model, (3600.0,))
        blocks = {"modal": pack(entries),
                  "pade": pack({k: v for k, v in entries.items() if not k.startswith("modal_")})}
        x = model.zone_spread() @ np.linspace(15.0, 27.0, model.n_zones)
        for label, block in blocks.items():
            if label == "modal" and "modal_lambda" not in entries:
                continue
            kernel = CKernel(block)
            for hour in range(24):
                t = 170 * 86400.0 + 3600.0 * hour
                t_out, t_ground, ghi, dni, dhi = _weather(t)
                e_out, _, e_ghi, e_dni, e_dhi = _weather(t + dt)
                end = (e_out, e_ghi, e_dni, e_dhi)
                want = want_step.step(t, x, t_out, t_ground, ghi, dni, dhi, end=end)
                got = kernel.step_ramp(dt, model.n_zones, t, x, t_out, t_ground, ghi, dni, dhi, end, None, 120.0,
                                       None, True, True)
                assert _relative(got, want) <= PER_STEP_RTOL, f"{name}, {label}, hour {hour}"
