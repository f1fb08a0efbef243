"""Rod description: sections, chambers, the clamped multi-section rod and its stiffness."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._geometry_nb import quaternion_from_matrix
from .._validation import SoftshapeError, as_array, as_finite_float, kernel_input
from ._rod_setup_kernels import section_params_nb, section_params_rows_nb

__all__ = ["RodChamber", "RodSection", "RodSpec", "intrinsic_curvature"]


def _pos(value: object, name: str, unit: str) -> float:
    return as_finite_float(value, name, unit=unit, positive=True)


@dataclass(frozen=True, kw_only=True)
class RodSection:
    """One section of constant cross-section and material.

    Parameters
    ----------
    length_m : float
        Section length [m], > 0.
    youngs_modulus_pa : float
        Young's modulus ``E`` [Pa], > 0.
    shear_modulus_pa : float
        Shear modulus ``G`` [Pa], > 0 (``E / (2 (1 + nu))`` for an isotropic material).
    second_moment_m4 : float or (float, float)
        Second moments of area ``(Ix, Iy)`` about ``d1`` and ``d2`` [m^4]; a scalar means
        ``Ix = Iy``. The torsional stiffness is ``G (Ix + Iy)``.
    linear_density_kg_m : float
        Mass per unit length ``mu`` [kg/m], >= 0.
    pressure_stiffening : bool
        Use ``E + P_k`` for the bending stiffness (the paper's Eq. 6); default True.
    """

    length_m: float
    youngs_modulus_pa: float
    shear_modulus_pa: float
    second_moment_m4: tuple[float, float]
    linear_density_kg_m: float
    pressure_stiffening: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "length_m", _pos(self.length_m, "RodSection.length_m", "m"))
        set_(
            self,
            "youngs_modulus_pa",
            _pos(self.youngs_modulus_pa, "RodSection.youngs_modulus_pa", "Pa"),
        )
        set_(
            self,
            "shear_modulus_pa",
            _pos(self.shear_modulus_pa, "RodSection.shear_modulus_pa", "Pa"),
        )
        I = np.atleast_1d(
            as_array(self.second_moment_m4, "RodSection.second_moment_m4", unit="m^4")
        )
        if I.shape == (1,):
            I = np.array([I[0], I[0]])
        if I.shape != (2,) or not np.all(I > 0):
            raise SoftshapeError(
                f"RodSection.second_moment_m4 = {I.tolist()} m^4: expected a positive number "
                "or a pair (Ix, Iy) of positive numbers"
            )
        set_(self, "second_moment_m4", (float(I[0]), float(I[1])))
        set_(
            self,
            "linear_density_kg_m",
            as_finite_float(
                self.linear_density_kg_m,
                "RodSection.linear_density_kg_m",
                unit="kg/m",
                nonnegative=True,
            ),
        )
        if not isinstance(self.pressure_stiffening, bool | np.bool_):
            raise SoftshapeError(
                f"RodSection.pressure_stiffening = {self.pressure_stiffening!r}: expected a bool"
            )
        set_(self, "pressure_stiffening", bool(self.pressure_stiffening))

    @classmethod
    def solid_circle(
        cls,
        *,
        length_m: float,
        radius_m: float,
        youngs_modulus_pa: float,
        poisson_ratio: float,
        density_kg_m3: float,
        pressure_stiffening: bool = False,
    ) -> RodSection:
        """A solid circular rod: ``I = pi r^4 / 4``, ``mu = rho pi r^2``, ``G = E/(2(1+nu))``."""
        r = _pos(radius_m, "radius_m", "m")
        nu = as_finite_float(poisson_ratio, "poisson_ratio")
        if not -1.0 < nu < 0.5 + 1e-12:
            raise SoftshapeError(f"poisson_ratio = {nu}: expected a value in (-1, 0.5]")
        E = _pos(youngs_modulus_pa, "youngs_modulus_pa", "Pa")
        rho = as_finite_float(density_kg_m3, "density_kg_m3", unit="kg/m^3", nonnegative=True)
        I = math.pi * r**4 / 4.0
        return cls(
            length_m=length_m,
            youngs_modulus_pa=E,
            shear_modulus_pa=E / (2 * (1 + nu)),
            second_moment_m4=(I, I),
            linear_density_kg_m=rho * math.pi * r * r,
            pressure_stiffening=pressure_stiffening,
        )


@dataclass(frozen=True, kw_only=True)
class RodChamber:
    """A pressure chamber acting on one section.

    Parameters
    ----------
    section : int
        Index (0-based) of the section it bends.
    angle_rad : float
        Angle ``beta`` of the chamber in the cross-section, from ``d1`` towards ``d2`` [rad].
    psi_m3 : float
        Pressure-to-moment gain ``Psi`` [m^3], >= 0: pressure ``P`` gives the material-frame
        moment ``Psi P (sin beta, -cos beta, 0)`` (the section bends away from the chamber).
    """

    section: int
    angle_rad: float
    psi_m3: float

    def __post_init__(self) -> None:
        if (
            isinstance(self.section, bool)
            or not isinstance(self.section, int | np.integer)
            or self.section < 0
        ):
            raise SoftshapeError(
                f"RodChamber.section = {self.section!r}: expected a 0-based section index (int)"
            )
        object.__setattr__(self, "section", int(self.section))
        object.__setattr__(
            self, "angle_rad", as_finite_float(self.angle_rad, "RodChamber.angle_rad", unit="rad")
        )
        object.__setattr__(
            self,
            "psi_m3",
            as_finite_float(self.psi_m3, "RodChamber.psi_m3", unit="m^3", nonnegative=True),
        )

    @property
    def moment_per_pa(self) -> np.ndarray:
        """Material-frame moment per unit pressure ``Psi (sin beta, -cos beta, 0)`` [m^3]."""
        return self.psi_m3 * np.array([math.sin(self.angle_rad), -math.cos(self.angle_rad), 0.0])


@dataclass(frozen=True, kw_only=True, eq=False)
class RodSpec:
    """A multi-section rod clamped at its base: the input of :func:`solve_statics`.

    Parameters
    ----------
    sections : sequence of RodSection
        Sections from base to tip (at least one).
    chambers : sequence of RodChamber
        Chambers; the pressure vector of a solve is ordered like this sequence.
    base_position_m : array_like, shape (3,)
        Clamp position ``p(0)`` [m] (world frame). Default origin.
    base_rotation : array_like, shape (3, 3)
        Clamp frame ``R(0) = [d1 d2 d3]`` (columns in world coordinates), a rotation matrix.
        Default identity (``d3 = +z``).
    """

    sections: tuple[RodSection, ...]
    chambers: tuple[RodChamber, ...] = ()
    base_position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        secs = (
            tuple(self.sections) if not isinstance(self.sections, RodSection) else (self.sections,)
        )
        if not secs or not all(isinstance(s, RodSection) for s in secs):
            raise SoftshapeError(
                f"RodSpec.sections = {self.sections!r}: expected a non-empty sequence of RodSection"
            )
        chs = (
            tuple(self.chambers) if not isinstance(self.chambers, RodChamber) else (self.chambers,)
        )
        for j, c in enumerate(chs):
            if not isinstance(c, RodChamber):
                raise SoftshapeError(f"RodSpec.chambers[{j}] = {c!r}: expected a RodChamber")
            if c.section >= len(secs):
                raise SoftshapeError(
                    f"RodSpec.chambers[{j}].section = {c.section}: the rod has only "
                    f"{len(secs)} section(s) (0-based index)"
                )
        set_(self, "sections", secs)
        set_(self, "chambers", chs)
        p0 = as_array(self.base_position_m, "RodSpec.base_position_m", shape=(3,), unit="m").copy()
        R0 = as_array(self.base_rotation, "RodSpec.base_rotation", shape=(3, 3)).copy()
        err = np.abs(R0.T @ R0 - np.eye(3)).max()
        if err > 1e-6 or np.linalg.det(R0) <= 0:
            raise SoftshapeError(
                f"RodSpec.base_rotation = {R0.tolist()}: expected a rotation matrix "
                f"(orthonormal columns d1 d2 d3, det +1; |R^T R - I| = {err:.2e})"
            )
        U, _, Vt = np.linalg.svd(R0)
        R0 = U @ Vt
        p0.flags.writeable = False
        R0.flags.writeable = False
        set_(self, "base_position_m", p0)
        set_(self, "base_rotation", R0)
        # cached arrays for the solver
        lens = np.array([s.length_m for s in secs])
        set_(self, "_sec_len", lens)
        set_(self, "_breaks", np.concatenate([[0.0], np.cumsum(lens)]))
        set_(self, "_length", float(self._breaks[-1]))
        set_(self, "_sec_E", np.array([s.youngs_modulus_pa for s in secs]))
        set_(self, "_sec_G", np.array([s.shear_modulus_pa for s in secs]))
        set_(self, "_sec_I", np.array([s.second_moment_m4 for s in secs]))
        set_(self, "_sec_mu", np.array([s.linear_density_kg_m for s in secs]))
        set_(self, "_sec_stiff", np.array([float(s.pressure_stiffening) for s in secs]))
        set_(self, "_ch_sec", np.array([c.section for c in chs], dtype=np.int64))
        set_(self, "_ch_dir", np.array([c.moment_per_pa for c in chs]).reshape(-1, 3))
        # the kernels' own conversion (Shepperd), so the initial state is that of the kernels
        set_(self, "_q0", quaternion_from_matrix(np.array(R0, dtype=float)))
        set_(self, "_q0_row", self._q0.reshape(1, 4))  # the clamp frame as one segment start
        set_(self, "_p0", p0.copy())  # writable: fast kernel dispatch
        I2 = self._sec_I
        nsec = len(secs)
        set_(self, "_sec_I3", np.stack([I2[:, 0], I2[:, 1], np.zeros(nsec)], axis=-1))
        set_(
            self,
            "_sec_GJ3",
            np.stack(
                [np.zeros(nsec), np.zeros(nsec), self._sec_G * (I2[:, 0] + I2[:, 1])], axis=-1
            ),
        )
        set_(self, "_sec_S", self._sec_I3 * self._sec_stiff[:, None])
        # the rod's arguments of the section-parameter kernels (after the pressures)
        set_(
            self,
            "_section_args",
            (
                self._ch_sec,
                self._ch_dir,
                self._sec_E,
                self._sec_stiff,
                self._sec_I3,
                self._sec_GJ3,
                self._sec_S,
            ),
        )
        inc = np.zeros((nsec, len(chs)))
        for j, c in enumerate(chs):
            inc[c.section, j] = 1.0
        set_(self, "_incidence", inc)

    # -- derived ------------------------------------------------------------------------------
    @property
    def n_sections(self) -> int:
        """Number of sections."""
        return len(self.sections)

    @property
    def n_chambers(self) -> int:
        """Number of chambers (length of the pressure vector)."""
        return len(self.chambers)

    @property
    def length_m(self) -> float:
        """Total length ``L`` [m]."""
        return self._length

    @property
    def section_breaks_m(self) -> np.ndarray:
        """Arc lengths of the section ends ``[0, L1, L1 + L2, ..., L]`` [m]."""
        return self._breaks.copy()

    def check_pressures(self, pressures_pa: object) -> np.ndarray:
        """Validate a pressure vector ``(n_chambers,)`` [Pa] and return it as float64."""
        if isinstance(pressures_pa, np.ndarray):
            P = pressures_pa if pressures_pa.dtype == np.float64 else pressures_pa.astype(float)
        else:
            P = np.asarray(pressures_pa, dtype=float)
        if P.shape != (self._ch_sec.shape[0],):
            P = as_array(pressures_pa, "pressures_pa", unit="Pa").reshape(-1)
            if P.shape != (self.n_chambers,):
                raise SoftshapeError(
                    f"pressures_pa has shape {np.shape(pressures_pa)}: expected "
                    f"({self.n_chambers},), one gauge pressure [Pa] per chamber"
                )
        # a handful of chambers: plain floats (np.isfinite costs a microsecond even on none)
        if not all(map(math.isfinite, P.tolist())):
            raise SoftshapeError(f"pressures_pa [Pa] = {P.tolist()}: contains non-finite values")
        return kernel_input(P)

    def section_stiffness(self, pressures_pa: object) -> tuple[np.ndarray, np.ndarray]:
        """Diagonal stiffness ``K_k`` [N m^2] and intrinsic curvature ``u*_k`` [1/m].

        Parameters
        ----------
        pressures_pa : array_like, shape (..., n_chambers)
            Chamber gauge pressures [Pa]; leading axes are batch axes.

        Returns
        -------
        K : ndarray, shape (..., n_sections, 3)
        ustar : ndarray, shape (..., n_sections, 3)
        """
        P = _check_pressure_batch(self, pressures_pa)
        kinv, ustar = _stiffness(self, P)
        return 1.0 / kinv, ustar

    def intrinsic_curvature(self, pressures_pa: object) -> np.ndarray:
        """Intrinsic curvature ``u*_k`` [1/m] of every section; see :func:`intrinsic_curvature`."""
        return intrinsic_curvature(self, pressures_pa)


def _check_pressure_batch(spec: RodSpec, pressures_pa: object) -> np.ndarray:
    """Pressures ``(..., n_chambers)`` [Pa] as a finite float64 array, or a clear error."""
    P = as_array(pressures_pa, "pressures_pa", unit="Pa")
    if P.ndim == 0 or P.shape[-1] != spec.n_chambers:
        raise SoftshapeError(
            f"pressures_pa has shape {P.shape}: expected (..., {spec.n_chambers}), one gauge "
            "pressure [Pa] per chamber along the last axis"
        )
    return P


def _stiffness(spec: RodSpec, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse stiffness and intrinsic curvature, both (..., n_sections, 3), of pressures
    ``P`` (..., n_chambers) [Pa] (validated)."""
    inc = spec._incidence  # (nsec, nc)
    Pk = P @ inc.T  # (..., nsec)
    Msum = inc @ (P[..., :, None] * spec._ch_dir)  # (..., nsec, 3)
    Eeff = spec._sec_E + Pk * spec._sec_stiff
    if not np.all(Eeff > 0):
        bad = np.argwhere(~(Eeff > 0))[0]
        k = int(bad[-1])
        where = f" (batch index {tuple(int(i) for i in bad[:-1])})" if P.ndim > 1 else ""
        raise SoftshapeError(
            f"pressures_pa: section {k} has E + P = {Eeff[tuple(bad)]:.6g} Pa <= 0{where} "
            "(pressure stiffening with a vacuum larger than Young's modulus)"
        )
    kinv = 1.0 / (Eeff[..., None] * spec._sec_I3 + spec._sec_GJ3)
    return kinv, kinv * Msum


def intrinsic_curvature(spec: RodSpec, pressures_pa: object) -> np.ndarray:
    """Intrinsic (pressure) curvature of every section, batched over pressure sets.

    ``u*_k = K_k^-1 sum_j Psi_j P_j (sin beta_j, -cos beta_j, 0)`` over the chambers ``j`` of
    section ``k``, with ``K_k = diag((E + P_k) Ix, (E + P_k) Iy, G (Ix + Iy))`` (``P_k`` the
    sum of the section's pressures when pressure stiffening is on, else 0).

    Parameters
    ----------
    spec : RodSpec
        The rod.
    pressures_pa : array_like, shape (..., n_chambers)
        Chamber gauge pressures [Pa]; leading axes are batch axes.

    Returns
    -------
    ndarray, shape (..., n_sections, 3)
        ``u*`` in the material frame of each section [1/m].
    """
    if not isinstance(spec, RodSpec):
        raise SoftshapeError(f"spec = {spec!r}: expected a RodSpec")
    return _stiffness(spec, _check_pressure_batch(spec, pressures_pa))[1]


def _section_params(spec: RodSpec, P: np.ndarray):
    """Inverse stiffness, intrinsic curvature and explicit pressure-sensitivity terms of one
    validated pressure vector ``P`` (n_chambers,).

    A rod without chambers has one set, kept on the spec and shared by its solves: read only.
    """
    nsec, nc = spec._sec_E.shape[0], spec._ch_sec.shape[0]
    if nc == 0:
        hit = spec.__dict__.get("_params_no_chambers")
        if hit is not None:
            return hit
    # one allocation; its row blocks are C-contiguous, writable (the kernels' layout)
    buf = np.empty((2 * (nsec + nc), 3))
    kinv = buf[:nsec]
    ustar = buf[nsec : 2 * nsec]
    ch_a = buf[2 * nsec : 2 * nsec + nc]
    ch_b = buf[2 * nsec + nc :]
    bad = section_params_nb(P, *spec._section_args, kinv, ustar, ch_a, ch_b)
    if bad >= 0:
        _stiffness(spec, P)  # raises the error that names the section
    if nc == 0:
        object.__setattr__(spec, "_params_no_chambers", (kinv, ustar, ch_a, ch_b))
    return kinv, ustar, ch_a, ch_b


def _section_params_rows(spec: RodSpec, P: np.ndarray):
    """:func:`_section_params` of every row of validated pressures ``P`` (m, n_chambers) with
    chambers: ``kinv``, ``ustar`` (m, nsec, 3), ``ch_a``, ``ch_b`` (m, nc, 3) (the same kernel
    per row; a row is a C-contiguous block, the layout of one solve)."""
    m, nc = P.shape
    nsec = spec._sec_E.shape[0]
    kinv = np.empty((m, nsec, 3))
    ustar = np.empty((m, nsec, 3))
    ch_a = np.empty((m, nc, 3))
    ch_b = np.empty((m, nc, 3))
    bad = section_params_rows_nb(
        np.ascontiguousarray(P), *spec._section_args, kinv, ustar, ch_a, ch_b
    )
    if bad >= 0:
        _stiffness(spec, P[bad])  # raises the error that names the section
    return kinv, ustar, ch_a, ch_b
