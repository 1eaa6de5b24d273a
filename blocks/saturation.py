"""Thrust saturation u(F) of (3) as its own block."""
from __future__ import annotations

from quadform import Block, Param
from quadform.kernel import Kernel, jitable


@jitable
def saturate(F: float, F_min: float, F_max: float) -> float:
    """u(F) of (3): F clipped to [F_m, F_M]."""
    return F_min if F < F_min else (F_max if F > F_max else F)


@jitable
def saturation_output(t, x, F, P, u, saturated):
    """Kernel: u = u(F) of (3) and the flag ``saturated``. P = (F_min, F_max)."""
    uF = saturate(F, P[0], P[1])
    u[0] = uF
    saturated[0] = 1.0 if uF != F else 0.0
    return 0


class ThrustSaturation(Block):
    """u = u(F) of (3) with known bounds 0 < F_m < F_M (Remark 1)."""

    type_name = "thrust_saturation"
    summary = "thrust saturation (3)"
    params = (
        Param("F_min", "float", 20.0, "lower bound F_m (Section IV)", unit="N", low=0.0),
        Param("F_max", "float", 100.0, "upper bound F_M (Section IV)", unit="N", positive=True),
    )

    def setup(self, p) -> None:
        if not p.F_min < p.F_max:
            from quadform.errors import ParamError
            raise ParamError(f"block {self.name!r} (thrust_saturation): need F_min < F_max, got {p.F_min} and {p.F_max}")
        self.add_input("F", (), "N", "commanded thrust F")
        self.add_output("u", (), "N", "saturated thrust u(F)")
        self.add_output("saturated", (), "1", "1 while F is outside [F_m, F_M], else 0")

    def output(self, t, x, u, p):
        F = float(u[0])
        uF = saturate(F, p.F_min, p.F_max)
        return uF, float(uF != F)

    def kernel(self) -> Kernel:
        return Kernel((self.p.F_min, self.p.F_max), output=saturation_output)
