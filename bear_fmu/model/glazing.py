"""Angular solar optics of a window's glass layers from their normal-incidence transmittance and reflectances.

A pane is a slab of absorbing glass between two uncoated faces. At normal incidence its solar transmittance T and
reflectance R fix the faces' reflectance r and the slab's one-pass internal transmittance t (multiple
reflections inside the slab: T = t (1 - r)^2 / (1 - r^2 t^2), R = r (1 + t T)), hence the glass's refractive
index from r = ((n - 1) / (n + 1))^2. At incidence theta the faces reflect by Fresnel's equations for each
polarisation at the refraction angle theta' (sin theta = n sin theta'), the light inside travels 1 / cos theta'
times as far (t^(1 / cos theta')), and the pane's T and R are the mean of the two polarisations. Panes separated
by gas combine with their inter-reflections. This is the method the EnergyPlus Engineering Reference gives for
glazing layers described by spectral-average normal values.

A pane: (solar transmittance, front reflectance, back reflectance) at normal incidence, front facing outside;
a face's reflectance that differs from the other's gives that side's own index.

A simple glazing system (a window given by its U-factor and SHGC alone) is one equivalent layer whose angular
optics are not Fresnel's but the simple window model's (Arasteh, Kohler and Griffith 2009, as the EnergyPlus
Engineering Reference gives it): ten families of measured windows, A to J, each a pair of quartic polynomials in
cos(theta) for the transmittance and reflectance relative to normal incidence, and a window takes the family of
its region of the U-SHGC plane, blended linearly across the regions' borders (`simple_curves`).
"""

from __future__ import annotations

import numpy as np

Pane = tuple[float, float, float]
Simple = tuple[float, float]  # a simple glazing system's (U-factor W/m2K, films included; SHGC)

# The simple window model's families: transmittance curve T(c) = sum a_k c^k (k = 1..4, c = cos theta) and
# reflectance curve R(c) = sum b_k c^k (k = 0..4) - T(c), both relative to normal incidence.
_TRANSMITTANCE = {
    "A": (3.36, -3.85, 1.49, 0.01), "B": (2.83, -2.42, 0.04, 0.55), "C": (2.45, -1.58, -0.64, 0.77),
    "D": (2.85, -2.58, 0.40, 0.35), "E": (1.51, 2.49, -5.87, 2.88), "F": (1.21, 3.14, -6.37, 3.03),
    "G": (1.09, 3.54, -6.84, 3.23), "H": (0.98, 3.83, -7.13, 3.33), "I": (0.79, 3.93, -6.86, 3.15),
    "J": (0.08, 6.02, -8.84, 3.74)}
_REFLECTANCE = {
    "A": (1.0, -0.70, 2.57, -3.20, 1.33), "B": (1.0, -1.87, 6.50, -7.86, 3.23), "C": (1.0, -2.52, 8.40, -9.86, 3.99),
    "D": (1.0, -1.85, 6.40, -7.64, 3.11), "E": (1.0, -1.57, 5.60, -6.82, 2.80), "F": (1.0, -3.15, 10.98, -13.14, 5.32),
    "G": (1.0, -3.25, 11.32, -13.54, 5.49), "H": (1.0, -3.39, 11.70, -13.94, 5.64),
    "I": (1.0, -4.06, 13.55, -15.74, 6.27), "J": (1.0, -4.35, 14.27, -16.32, 6.39)}
# Blends of families the model's regions take, as weights.
_BLENDS = {"FGHI": {"F": 0.25, "G": 0.25, "H": 0.25, "I": 0.25}, "FH": {"F": 0.5, "H": 0.5},
           "BDCD": {"B": 0.25, "C": 0.25, "D": 0.5}}
# Per band of U, the family (or blend) along SHGC: piecewise linear between (family, SHGC) points, flat beyond
# them. The bands by U (W/m2K): low below 1.4195, middle from 1.7034 to 3.4068, high above 4.5424; linear in U
# from one band's curve to the next between those limits.
_LOW = (("J", 0.35), ("E", 0.45))
_MIDDLE = (("FH", 0.25), ("FGHI", 0.30), ("FGHI", 0.50), ("E", 0.55))
_HIGH = (("D", 0.30), ("BDCD", 0.45), ("BDCD", 0.60), ("A", 0.65))
_BANDS = ((1.4195, _LOW), (1.7034, _MIDDLE), (3.4068, _MIDDLE), (4.5424, _HIGH))


def check_pane(pane: Pane, what: str) -> None:
    """ValueError naming `what` unless the pane's transmittance and reflectances are in [0, 1] and T + R <= 1."""
    t, front, back = pane
    if not all(0.0 <= v <= 1.0 for v in pane) or t + max(front, back) > 1.0:
        raise ValueError(f"{what}: a glass layer needs 0 <= T, R <= 1 and T + R <= 1, got T = {t}, "
                         f"R front = {front}, R back = {back}")


def _band_weights(points: tuple[tuple[str, float], ...], shgc: float) -> dict[str, float]:
    """Families A..J, weighted, of one band's curve at an SHGC."""
    xs = [x for _, x in points]
    out: dict[str, float] = {}
    for k, (name, _) in enumerate(points):
        w = float(np.interp(shgc, xs, np.eye(len(points))[k]))
        for family, share in _BLENDS.get(name, {name: 1.0}).items():
            out[family] = out.get(family, 0.0) + w * share
    return out


def family_weights(u_value: float, shgc: float) -> dict[str, float]:
    """The simple window model's families A..J, weighted (summing to 1), of a simple glazing system of U-factor
    (W/m2K) and SHGC."""
    position = float(np.interp(u_value, [u for u, _ in _BANDS], np.arange(len(_BANDS))))
    low = int(np.floor(position))
    high = min(low + 1, len(_BANDS) - 1)
    weights: dict[str, float] = {}
    for index, share in ((low, 1.0 - (position - low)), (high, position - low)):
        for family, w in _band_weights(_BANDS[index][1], shgc).items():
            weights[family] = weights.get(family, 0.0) + share * w
    return weights


def simple_curves(simple: Simple, cos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simple window model's (transmittance, reflectance) curves, relative to normal incidence, of a simple
    glazing system (U W/m2K, SHGC) at cos theta: 1 and 0 at normal incidence, 0 and 1 at grazing."""
    c = np.asarray(cos, dtype=float)
    powers = np.stack([c ** k for k in range(5)])
    t_curve = np.zeros_like(c)
    r_curve = np.zeros_like(c)
    for family, w in family_weights(*simple).items():
        t_family = np.tensordot(np.array((0.0, *_TRANSMITTANCE[family])), powers, axes=1)
        t_curve += w * t_family
        r_curve += w * (np.tensordot(np.array(_REFLECTANCE[family]), powers, axes=1) - t_family)
    # The families' fits miss 1 and 0 at normal incidence by up to 0.02: the layer's own values hold there.
    normal = c >= 1.0
    return np.where(normal, 1.0, t_curve), np.where(normal, 0.0, r_curve)


def _faces(t_normal: float, r_normal: float) -> tuple[float, float]:
    """(face reflectance r, one-pass internal transmittance t) of a slab with normal-incidence T and R."""
    if t_normal <= 0.0:
        return r_normal, 0.0
    # Eliminating t from T and R leaves (2 - R) r^2 - beta r + R = 0; its smaller root is the physical r.
    beta = t_normal ** 2 - r_normal ** 2 + 2.0 * r_normal + 1.0
    r = (beta - np.sqrt(beta ** 2 - 4.0 * (2.0 - r_normal) * r_normal)) / (2.0 * (2.0 - r_normal))
    if r <= 0.0:
        return 0.0, t_normal
    return float(r), float(min((r_normal - r) / (r * t_normal), 1.0))


def _slab(r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) of a slab of face reflectance r and one-pass transmittance t, its inner reflections summed."""
    with np.errstate(invalid="ignore", divide="ignore"):
        transmitted = t * (1.0 - r) ** 2 / (1.0 - (r * t) ** 2)
    transmitted = np.nan_to_num(transmitted)  # r = 1 (grazing): nothing passes
    return transmitted, r + r * t * transmitted


def _side(t_normal: float, r_normal: float, cos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) of light entering one face of a pane at incidence cos theta, that face's normal values given."""
    r0, t0 = _faces(t_normal, r_normal)
    n = (1.0 + np.sqrt(r0)) / (1.0 - np.sqrt(r0))
    cos_in = np.sqrt(1.0 - (1.0 - cos ** 2) / n ** 2)  # cos theta' inside the glass
    with np.errstate(invalid="ignore", divide="ignore"):
        r_s = ((cos - n * cos_in) / (cos + n * cos_in)) ** 2
        r_p = ((cos_in - n * cos) / (cos_in + n * cos)) ** 2
    t = t0 ** (1.0 / cos_in)
    (ts, rs), (tp, rp) = _slab(r_s, t), _slab(r_p, t)
    return 0.5 * (ts + tp), 0.5 * (rs + rp)


def _simple_layer(panes: tuple[Pane, ...], simple: Simple, cos: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`optics` of a simple glazing system's one equivalent layer: its normal values along the model's curves."""
    if len(panes) != 1:
        raise ValueError(f"a simple glazing system is one equivalent layer, got {len(panes)} layers")
    t0, r0, _ = panes[0]
    t_curve, r_curve = simple_curves(simple, cos)
    t = np.clip(t0 * t_curve, 0.0, 1.0)
    r = np.clip(r0 * (1.0 - r_curve) + r_curve, 0.0, 1.0 - t)
    return t, r, (1.0 - t - r)[None]


def optics(panes: tuple[Pane, ...], aoi: np.ndarray | float, simple: Simple | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(transmittance, reflectance, absorptance per layer (layers, ...)) of glass layers, outside first, for
    light from outside at incidence aoi (degrees, >= 90: none), every inter-reflection between them counted;
    simple: the (U, SHGC) of a simple glazing system whose equivalent layer `panes` is (the model's curves).

    In gap k (0 outside, N inside) light runs inward, f_k, and outward, b_k, with f_0 = 1 and b_N = 0; layer i
    passes f_i = T_i f_(i-1) + Rb_i b_i and b_(i-1) = Rf_i f_(i-1) + T_i b_i, and absorbs the rest of what meets it.
    """
    cos = np.cos(np.radians(np.clip(np.asarray(aoi, dtype=float), 0.0, 90.0)))
    lit = cos > 1e-9  # 90 degrees: no light, whatever cos's rounding
    if simple is not None:
        return _simple_layer(panes, simple, np.where(lit, cos, 0.0))
    n = len(panes)
    # Fresnel's faces reflect all at grazing incidence, where the layers' system has no solution: masked below.
    cos_lit = np.maximum(cos, 1e-6)
    sides = [(_side(t, front, cos_lit), _side(t, back, cos_lit)) for t, front, back in panes]
    matrix = np.zeros(cos.shape + (2 * n, 2 * n))
    rhs = np.zeros(cos.shape + (2 * n,))
    for i, ((t, r_front), (_, r_back)) in enumerate(sides, start=1):
        f, b = i - 1, n + i - 1  # rows and columns of f_i and b_(i-1)
        matrix[..., f, f] = 1.0
        matrix[..., b, b] = 1.0
        if i > 1:  # f_(i-1) is unknown
            matrix[..., f, f - 1] = -t
            matrix[..., b, f - 1] = -r_front
        else:
            rhs[..., f] = t
            rhs[..., b] = r_front
        if i < n:  # b_i is unknown
            matrix[..., f, b + 1] = -r_back
            matrix[..., b, b + 1] = -t
    x = np.linalg.solve(matrix, rhs[..., None])[..., 0]
    inward = np.concatenate([np.ones(cos.shape + (1,)), x[..., :n]], axis=-1)  # f_0 .. f_N
    outward = np.concatenate([x[..., n:], np.zeros(cos.shape + (1,))], axis=-1)  # b_0 .. b_N
    absorbed = np.stack([(1.0 - t - r_front) * inward[..., i] + (1.0 - t - r_back) * outward[..., i + 1]
                         for i, ((t, r_front), (_, r_back)) in enumerate(sides)])
    return np.where(lit, inward[..., n], 0.0), np.where(lit, outward[..., 0], 1.0), np.where(lit, absorbed, 0.0)


def transmittance(panes: tuple[Pane, ...], aoi: np.ndarray | float, simple: Simple | None = None) -> np.ndarray:
    """Solar transmittance of glass layers (outside first) at incidence aoi (degrees, >= 90: none)."""
    return optics(panes, aoi, simple)[0]


def absorptance(panes: tuple[Pane, ...], aoi: np.ndarray | float, simple: Simple | None = None) -> np.ndarray:
    """Solar absorptance of each glass layer (outside first; shape (layers, ...)) at incidence aoi (degrees)."""
    return optics(panes, aoi, simple)[2]


def _relative(values: np.ndarray, normal: float) -> np.ndarray:
    """Values over their normal-incidence one (1 where that is nil: no angular information)."""
    return values / normal if normal > 0.0 else np.ones_like(values)


def relative_transmittance(panes: tuple[Pane, ...], aoi: np.ndarray | float, simple: Simple | None = None
                           ) -> np.ndarray:
    """Transmittance at incidence aoi (degrees) over that at normal incidence."""
    return _relative(transmittance(panes, aoi, simple), float(transmittance(panes, 0.0, simple)))


def relative_absorptance(panes: tuple[Pane, ...], aoi: np.ndarray | float, simple: Simple | None = None
                         ) -> np.ndarray:
    """The layers' summed absorptance at incidence aoi (degrees) over that at normal incidence."""
    return _relative(absorptance(panes, aoi, simple).sum(axis=0), float(absorptance(panes, 0.0, simple).sum()))
