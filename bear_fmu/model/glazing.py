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
"""

from __future__ import annotations

import numpy as np

Pane = tuple[float, float, float]


def check_pane(pane: Pane, what: str) -> None:
    """ValueError naming `what` unless the pane's transmittance and reflectances are in [0, 1] and T + R <= 1."""
    t, front, back = pane
    if not all(0.0 <= v <= 1.0 for v in pane) or t + max(front, back) > 1.0:
        raise ValueError(f"{what}: a glass layer needs 0 <= T, R <= 1 and T + R <= 1, got T = {t}, "
                         f"R front = {front}, R back = {back}")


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


def optics(panes: tuple[Pane, ...], aoi: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(transmittance, reflectance, absorptance per layer (layers, ...)) of glass layers, outside first, for
    light from outside at incidence aoi (degrees, >= 90: none), every inter-reflection between them counted.

    In gap k (0 outside, N inside) light runs inward, f_k, and outward, b_k, with f_0 = 1 and b_N = 0; layer i
    passes f_i = T_i f_(i-1) + Rb_i b_i and b_(i-1) = Rf_i f_(i-1) + T_i b_i, and absorbs the rest of what meets it.
    """
    cos = np.cos(np.radians(np.clip(np.asarray(aoi, dtype=float), 0.0, 90.0)))
    n = len(panes)
    sides = [(_side(t, front, cos), _side(t, back, cos)) for t, front, back in panes]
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
    lit = cos > 0.0
    return np.where(lit, inward[..., n], 0.0), np.where(lit, outward[..., 0], 1.0), np.where(lit, absorbed, 0.0)


def transmittance(panes: tuple[Pane, ...], aoi: np.ndarray | float) -> np.ndarray:
    """Solar transmittance of glass layers (outside first) at incidence aoi (degrees, >= 90: none)."""
    return optics(panes, aoi)[0]


def absorptance(panes: tuple[Pane, ...], aoi: np.ndarray | float) -> np.ndarray:
    """Solar absorptance of each glass layer (outside first; shape (layers, ...)) at incidence aoi (degrees)."""
    return optics(panes, aoi)[2]


def _relative(values: np.ndarray, normal: float) -> np.ndarray:
    """Values over their normal-incidence one (1 where that is nil: no angular information)."""
    return values / normal if normal > 0.0 else np.ones_like(values)


def relative_transmittance(panes: tuple[Pane, ...], aoi: np.ndarray | float) -> np.ndarray:
    """Transmittance at incidence aoi (degrees) over that at normal incidence."""
    return _relative(transmittance(panes, aoi), float(transmittance(panes, 0.0)))


def relative_absorptance(panes: tuple[Pane, ...], aoi: np.ndarray | float) -> np.ndarray:
    """The layers' summed absorptance at incidence aoi (degrees) over that at normal incidence."""
    return _relative(absorptance(panes, aoi).sum(axis=0), float(absorptance(panes, 0.0).sum()))
