"""The step vector z of the one step x' = F z: its blocks, in order, each with its size and unit.

Every physics uses the same layout; blocks a physics does not have are empty (size 0). The numpy step
(`step.Step`), the C step (`bear_fmu/native/step.c`) and the envelope's gains (`gains.EnvelopeGains`) all
address z through these names, never through offsets of their own.
"""

from __future__ import annotations

from dataclasses import dataclass

BLOCKS: tuple[tuple[str, str, str], ...] = (
    # name, unit, what
    ("state", "degC", "the state: zone air temperatures first, then the envelope's mass nodes"),
    ("weather", "degC, degC, W/m2", "T_out, T_ground, ghi"),
    ("occupants", "W/person", "the nominal occupants' heat per person beyond its term linear in the mean temperature"),
    ("convective", "W", "scheduled lights and equipment, convective part, per zone"),
    ("radiant", "W", "scheduled lights and equipment, long-wave radiant part, per zone (occupants' radiant added)"),
    ("shortwave", "W", "scheduled lights and equipment, short-wave (visible) part, per zone"),
    ("sun", "W/m2", "incident irradiance per opaque group, window beam and window diffuse group"),
    ("sky", "W/m2", "the hour's long-wave sky deficit sigma (T_out^4 - T_sky^4)"),
    ("air", "W", "heat added at each zone's air node (HVAC, other gains, occupants beyond nominal, airflows)"),
    ("films", "W", "each face's film correction (into the face; inside faces take it from their zone's air)"),
    ("links", "W", "each inside face's long-wave correction (into the face, out of its zone's radiant star)"),
)
SOURCE_BLOCKS = ("convective", "radiant", "shortwave", "sun", "sky")  # what `heat_map` takes through the network


@dataclass(frozen=True)
class StepLayout:
    """Sizes of the blocks of z: n states, m zones, the envelope's opaque (og) and window (wg) solar groups,
    convective films and inside long-wave links (0 under paper and classic)."""

    n_states: int
    n_zones: int
    opaque_groups: int = 0
    window_groups: int = 0
    n_films: int = 0
    n_links: int = 0
    envelope: bool = False

    def sizes(self) -> dict[str, int]:
        """Block name -> size, in the order of z."""
        m, e = self.n_zones, int(self.envelope)
        return {"state": self.n_states, "weather": 3, "occupants": 1, "convective": e * m, "radiant": e * m,
                "shortwave": e * m, "sun": self.opaque_groups + 2 * self.window_groups, "sky": e,
                "air": m, "films": self.n_films, "links": self.n_links}

    def offsets(self) -> dict[str, int]:
        """Block name -> index of its first element in z."""
        out, k = {}, 0
        for name, size in self.sizes().items():
            out[name] = k
            k += size
        return out

    def slice(self, name: str) -> slice:
        """The block's elements in z."""
        start = self.offsets()[name]
        return slice(start, start + self.sizes()[name])

    def index(self, name: str) -> int:
        """The index in z of a block's first element (T_out for "weather")."""
        return self.offsets()[name]

    @property
    def size(self) -> int:
        """Length of z."""
        return sum(self.sizes().values())

    @property
    def tail(self) -> slice:
        """The heat blocks after the occupants' (sources, air, films, links): what `heat_map` takes to W per state."""
        return slice(self.index("convective"), self.size)

    @property
    def sources(self) -> slice:
        """The source blocks (convective .. sky), contiguous."""
        return slice(self.index("convective"), self.index("air"))

    def describe(self) -> list[tuple[str, int, int, str, str]]:
        """(name, first index, size, unit, what) per block, in order."""
        sizes, offsets = self.sizes(), self.offsets()
        return [(name, offsets[name], sizes[name], unit, what) for name, unit, what in BLOCKS]
