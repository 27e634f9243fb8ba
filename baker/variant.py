"""The shading variant: which baked representation a frame's lighting is drawn from, and which
layers go with it. One value, parsed from text in one place (`Variant.parse`: the command line's
--mode, the toml's [render] mode) and passed everywhere else as it is.

    BASE[+probes][+sun]

    base     flat           the irradiance map at the geometric normal (no normal mapping)
             sh             the SH L2 lightmap
             dominant       irradiance + dominant direction (Unity-style directional lightmap)
             ad             the talk's pair: ambient + one directional light per texel
             ad-unfiltered  the pair fitted along the unfiltered direction (a study's reference)
    +probes  the reflection probes' specular (ad only; the scene must name [[reflection_probe]])
    +sun     the sun as its own layer: the maps without the sun's direct light, the sun shaded per
             pixel times its baked shadow mask (the scene must have a [sun])

Shading formulas: viewer/shading.py; the layer and the probes: docs/sun.md, docs/reflections.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

from baker.errors import DirlightError


class Base(enum.Enum):
    FLAT = "flat"
    SH = "sh"
    DOMINANT = "dominant"
    AD = "ad"
    AD_UNFILTERED = "ad-unfiltered"

    def __str__(self) -> str:
        return self.value


PROBES = "+probes"
SUN = "+sun"
STUDY_BASES = (Base.AD_UNFILTERED,)  # bases kept for measuring others, not for shipping


@dataclass(frozen=True)
class Variant:
    """A base representation with its optional layers (module docstring)."""

    base: Base = Base.AD
    probes: bool = False  # the reflection probes' specular
    sun: bool = False  # the sun as its own layer

    def __post_init__(self) -> None:
        if not isinstance(self.base, Base):
            raise TypeError(f"Variant.base must be a Base, got {self.base!r}")
        if self.probes and self.base is not Base.AD:
            raise DirlightError(f"the reflection probes go with the ad pair only, not {self.base}")

    @classmethod
    def parse(cls, text: str) -> Variant:
        """"ad+probes+sun" -> Variant(Base.AD, probes=True, sun=True); one error line otherwise."""
        name = str(text).strip()
        sun = name.endswith(SUN)
        name = name.removesuffix(SUN) if sun else name
        probes = name.endswith(PROBES)
        name = name.removesuffix(PROBES) if probes else name
        try:
            base = Base(name)
        except ValueError:
            raise DirlightError(f"unknown shading variant {text!r}: BASE[{PROBES}][{SUN}], BASE one of "
                                f"{', '.join(b.value for b in Base)}") from None
        return cls(base, probes, sun)

    def __str__(self) -> str:
        return f"{self.base}{PROBES if self.probes else ''}{SUN if self.sun else ''}"

    def with_sun(self, on: bool) -> Variant:
        return replace(self, sun=bool(on))

    def with_probes(self, on: bool) -> Variant:
        return replace(self, probes=bool(on))

    def with_base(self, base: Base) -> Variant:
        """The same layers on another base (the probes dropped where the base takes none)."""
        return replace(self, base=base, probes=self.probes and base is Base.AD)

    def check(self, scene) -> Variant:
        """This variant, when `scene` has what it needs; else one error line (before any bake)."""
        if self.sun and scene.sun is None:
            raise DirlightError(f"{self}: {scene.path} has no [sun] for the sun layer")
        if self.probes and not scene.reflection_probes:
            raise DirlightError(f"{self}: {scene.path} names no [[reflection_probe]]")
        return self

    @classmethod
    def all(cls) -> tuple[Variant, ...]:
        """Every variant there is: each base with and without the sun, ad also with the probes."""
        out = []
        for base in Base:
            for probes in (False, True) if base is Base.AD else (False,):
                out += [cls(base, probes, False), cls(base, probes, True)]
        return tuple(out)


def default_variant(scene) -> Variant:
    """The scene's own: its [render] mode (ad unless set), the probes with the ad pair where the
    scene names any, the sun layer where it has a [sun] whose layer is on (the default)."""
    base = scene.render_mode
    probes = base is Base.AD and bool(scene.reflection_probes)
    return Variant(base, probes, scene.sun is not None and scene.sun.layer)


def parse_list(text: str) -> tuple[Variant, ...]:
    """"flat,ad+sun" -> the variants in order, each once; one error line otherwise."""
    names = [m.strip() for m in str(text).split(",") if m.strip()]
    if not names:
        raise DirlightError(f"expected a comma-separated list of shading variants, got {text!r}")
    return tuple(dict.fromkeys(Variant.parse(n) for n in names))
