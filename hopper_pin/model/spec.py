"""``HopperSpec``: a frozen, hashable, picklable recipe for a hopper.

It carries the robot file's plain URDF text (after xacro) with its SHA-256, the file's name and
source for reports, and the parameter overrides. Equality and hashing use the hash, not the
text. ``load()`` never runs xacro, so a spec from a result file or another process is safe to
build. This is what caches, result files and worker processes receive.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

from hopper_pin.errors import HopperModelError


@dataclass(frozen=True)
class HopperSpec:
    """Robot file identity (``sha256`` of ``urdf``), names, and ``overrides`` as (name, value) pairs."""

    sha256: str
    urdf: str = field(compare=False, repr=False)
    name: str = "hopper"
    source: str = "<urdf>"
    overrides: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if hashlib.sha256(self.urdf.encode()).hexdigest() != self.sha256:
            raise HopperModelError(
                f"{self.source}: robot description does not match its sha256 {self.sha256[:12]}..."
            )

    def load(self):
        """Build the :class:`~hopper_pin.model.hopper.Hopper` (parses the URDF; no xacro)."""
        from hopper_pin.model.hopper import from_urdf

        return from_urdf(self.urdf, self.source, self.name, dict(self.overrides))

    def with_overrides(self, overrides: dict[str, object]) -> HopperSpec:
        merged = dict(self.overrides)
        merged.update({k: str(v) for k, v in overrides.items()})
        return HopperSpec(self.sha256, self.urdf, self.name, self.source, tuple(sorted(merged.items())))

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "source": self.source,
            "sha256": self.sha256,
            "overrides": dict(self.overrides),
            "urdf": self.urdf,
        }

    @classmethod
    def from_json(cls, data: dict) -> HopperSpec:
        try:
            overrides = tuple(sorted((str(k), str(v)) for k, v in dict(data.get("overrides", {})).items()))
            return cls(
                str(data["sha256"]),
                str(data["urdf"]),
                str(data.get("name", "hopper")),
                str(data.get("source", "<urdf>")),
                overrides,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise HopperModelError(
                f"robot description in result file: missing or malformed ({exc})"
            ) from None
