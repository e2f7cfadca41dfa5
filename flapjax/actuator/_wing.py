"""Wing geometry (Zhang & Deng 2017, Sec. II-B).

A wing is described either by the summary parameters of Table I
(:class:`Wing`) or by a parametric planform c(r) (:class:`PlanformWing`), whose
moments are integrated by Gauss-Legendre quadrature and are differentiable with
respect to its shape parameters. Everything is SI: lengths in m, mass in kg,
inertia in kg m^2, areal density in kg/m^2.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = ["Wing", "PlanformWing", "offset_correction", "stack"]


class Wing(eqx.Module):
    """Summary wing parameters, already corrected for the wing offset (Table I).

    Fields:
        span_m: wing length R_w.
        chord_m: mean chord c̄.
        r1_hat: non-dimensional radius of the first moment r̂1.
        r2_hat: non-dimensional radius of the second moment r̂2 (moment = r̂2²).
        r3_hat: non-dimensional radius of the third moment r̂3 (moment = r̂3³).
        areal_density_kg_m2: ρ_w, the areal density that carries the inertia,
            J_w = ρ_w R_w³ c̄ r̂2² (eq. (1)). Held fixed when the geometry changes,
            so that J_w scales with R_w and c̄.
        offset_m: the wing offset d_w (informative: the summary is already corrected).
        mass_kg: the wing mass m (informative; the dynamics use J_w).
    """

    span_m: Float[Array, ""]
    chord_m: Float[Array, ""]
    r2_hat: Float[Array, ""]
    r3_hat: Float[Array, ""]
    areal_density_kg_m2: Float[Array, ""]
    r1_hat: Float[Array, ""]
    offset_m: Float[Array, ""]
    mass_kg: Float[Array, ""]

    def __init__(self, span_m, chord_m, r2_hat, r3_hat, areal_density_kg_m2, r1_hat=0.5, offset_m=0.0, mass_kg=jnp.nan):
        f = lambda x: jnp.asarray(x, dtype=jnp.float64)
        self.span_m = f(span_m)
        self.chord_m = f(chord_m)
        self.r2_hat = f(r2_hat)
        self.r3_hat = f(r3_hat)
        self.areal_density_kg_m2 = f(areal_density_kg_m2)
        self.r1_hat = f(r1_hat)
        self.offset_m = f(offset_m)
        self.mass_kg = f(mass_kg)

    @classmethod
    def from_table(cls, mass_kg, span_m, offset_m, chord_m, r2_hat, r3_hat, inertia_kg_m2, r1_hat=0.5) -> "Wing":
        """Build from a Table I row (SI units). The areal density is chosen so that
        eq. (1) reproduces the tabulated J_w exactly."""
        rho = jnp.asarray(inertia_kg_m2) / (jnp.asarray(span_m) ** 3 * jnp.asarray(chord_m) * jnp.asarray(r2_hat) ** 2)
        return cls(span_m, chord_m, r2_hat, r3_hat, rho, r1_hat=r1_hat, offset_m=offset_m, mass_kg=mass_kg)

    @property
    def area_m2(self) -> Float[Array, ""]:
        """Wing area S = R_w c̄."""
        return self.span_m * self.chord_m

    @property
    def second_moment(self) -> Float[Array, ""]:
        """r̂2² (non-dimensional second moment of area)."""
        return self.r2_hat**2

    @property
    def third_moment(self) -> Float[Array, ""]:
        """r̂3³ (non-dimensional third moment of area)."""
        return self.r3_hat**3

    @property
    def inertia_kg_m2(self) -> Float[Array, ""]:
        """J_w = ρ_w R_w³ c̄ r̂2², Zhang & Deng eq. (1)."""
        return self.areal_density_kg_m2 * self.span_m**3 * self.chord_m * self.second_moment

    @property
    def center_of_pressure_m(self) -> Float[Array, ""]:
        """r_cp = R_w r̂3³ / r̂2², Zhang & Deng eq. (5)."""
        return self.span_m * self.third_moment / self.second_moment

    @property
    def lift_area_moment_m4(self) -> Float[Array, ""]:
        """R_w³ c̄ r̂2², the area moment in the lift of eq. (3)."""
        return self.span_m**3 * self.chord_m * self.second_moment

    @property
    def drag_area_moment_m5(self) -> Float[Array, ""]:
        """R_w⁴ c̄ r̂3³, the area moment in B_s2 of eq. (3)."""
        return self.span_m**4 * self.chord_m * self.third_moment


def offset_correction(span_m, chord_m, r1_hat, r2_hat, r3_hat, offset_m):
    """Move the moments from the wing root O to the stroke axis O', eq. (2).

    Arguments:
        span_m, chord_m: R_w and c̄ about the wing root.
        r1_hat, r2_hat, r3_hat: non-dimensional radii r̂1, r̂2, r̂3 about the root.
        offset_m: d_w, the distance from the stroke axis to the wing root.

    Returns:
        ``(span, chord, r1_hat, r2_hat, r3_hat)`` about the stroke axis (primed).
    """
    R, d = span_m, offset_m
    Rp = R + d
    cp = R * chord_m / Rp
    m1 = (R * r1_hat + d) / Rp
    m2 = (R**2 * r2_hat**2 + 2 * d * R * r1_hat + d**2) / Rp**2
    m3 = (R**3 * r3_hat**3 + 3 * d * R**2 * r2_hat**2 + 3 * d**2 * R * r1_hat + d**3) / Rp**3
    return Rp, cp, m1, jnp.sqrt(m2), jnp.cbrt(m3)


class PlanformWing(eqx.Module):
    """A parametric planform c(r) = c_scale · ξ^(p−1) (1 − ξ)^(q−1), ξ = r/R_w.

    This is Ellington's beta-distribution planform; ``p = q = 1`` is a
    rectangle. The chord scale is set so that the mean chord equals ``chord_m``;
    the moments are the beta function's closed forms (exact, differentiable).

    Fields:
        span_m: R_w (root to tip, before the offset correction).
        chord_m: mean chord c̄.
        p, q: shape exponents.
        areal_density_kg_m2: membrane areal density ρ_w (eq. (1)).
        offset_m: wing offset d_w from the stroke axis (eq. (2)).
    """

    span_m: Float[Array, ""]
    chord_m: Float[Array, ""]
    p: Float[Array, ""]
    q: Float[Array, ""]
    areal_density_kg_m2: Float[Array, ""]
    offset_m: Float[Array, ""]

    def __init__(self, span_m, chord_m, p=2.0, q=1.5, areal_density_kg_m2=0.1, offset_m=0.0):
        f = lambda x: jnp.asarray(x, dtype=jnp.float64)
        self.span_m, self.chord_m, self.p, self.q = f(span_m), f(chord_m), f(p), f(q)
        self.areal_density_kg_m2, self.offset_m = f(areal_density_kg_m2), f(offset_m)

    def shape(self, xi):
        """Unnormalised chord shape ξ^(p−1)(1−ξ)^(q−1)."""
        return xi ** (self.p - 1) * (1 - xi) ** (self.q - 1)

    def chord_at(self, r_m):
        """c(r) in metres, mean chord ``chord_m`` over [0, R_w] (normalised by B(p, q))."""
        p, q = self.p, self.q
        beta = jnp.exp(jax.scipy.special.gammaln(p) + jax.scipy.special.gammaln(q) - jax.scipy.special.gammaln(p + q))
        return self.chord_m * self.shape(r_m / self.span_m) / beta

    def moments(self):
        """(r̂1, r̂2, r̂3) about the wing root.

        ∫₀¹ ξ^k c dξ / ∫₀¹ c dξ = B(p+k, q)/B(p, q) for the beta planform, so the
        moments are exact rational functions of p, q (no quadrature error, smooth
        gradients even where the tip behaves like (1−ξ)^(q−1) with q < 2).
        """
        p, q = self.p, self.q
        m1 = p / (p + q)
        m2 = m1 * (p + 1) / (p + q + 1)
        m3 = m2 * (p + 2) / (p + q + 2)
        return m1, jnp.sqrt(m2), jnp.cbrt(m3)

    def to_wing(self) -> Wing:
        """The offset-corrected summary :class:`Wing` (eqs. (1), (2))."""
        r1, r2, r3 = self.moments()
        R, c, r1p, r2p, r3p = offset_correction(self.span_m, self.chord_m, r1, r2, r3, self.offset_m)
        # ρ_w is unchanged by the offset: the corrected R', c̄' keep the area R c̄.
        mass = self.areal_density_kg_m2 * self.span_m * self.chord_m
        return Wing(R, c, r2p, r3p, self.areal_density_kg_m2, r1_hat=r1p, offset_m=self.offset_m, mass_kg=mass)


def stack(items):
    """Stack a list of same-structure modules into one batched pytree (leading axis)."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *items)
