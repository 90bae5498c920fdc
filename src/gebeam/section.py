"""Cross-section properties: stiffness C and inertia rhoA, rhoI in the section frame.

The section frame is (t1, t2, t3): t1 and t2 span the cross-section, t3 is normal to it (the beam
tangent in the reference state).  The constitutive law is linear in the material strains,
``[N; M] = C [Gamma; K]`` (seed eq. 12 with C constant), with by default
``C = diag(GA1, GA2, EA, EI1, EI2, GJ)``.

>>> s = Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=500, EI2=500, GJ=500, rhoA=1.0, rhoI=(10, 10, 20))
>>> s.C.diagonal()
array([10000., 10000., 10000.,   500.,   500.,   500.])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Section"]


@dataclass(frozen=True)
class Section:
    """A beam cross-section.

    Parameters
    ----------
    EA, GA1, GA2, EI1, EI2, GJ : float
        Axial, shear (along t1, t2), bending (about t1, t2) and torsional stiffness.
    rhoA : float
        Mass per unit length.
    rhoI : float, 3 floats or 3x3
        Rotational inertia per unit length in the section frame.  A 3x3 matrix is used as it is,
        3 numbers are ``diag(I1, I2, J)``, and one number ``I`` means a symmetric section,
        ``diag(I, I, 2 I)`` (the polar inertia is the sum of the two bending ones).
    C : 6x6, optional
        A full symmetric stiffness matrix (order Gamma1, Gamma2, Gamma3, K1, K2, K3), overriding the
        six scalars.
    name : str
        Name used in model files.
    """

    EA: float = 0.0
    GA1: float = 0.0
    GA2: float = 0.0
    EI1: float = 0.0
    EI2: float = 0.0
    GJ: float = 0.0
    rhoA: float = 0.0
    rhoI: object = 0.0
    C_full: object = field(default=None)
    name: str = ""

    def __post_init__(self):
        # The checks of C and rhoI: finite, symmetric, positive (semi-)definite.  A diagonal matrix
        # (the six scalars; rhoI as one number or three) is symmetric and its eigenvalues are its
        # diagonal entries, so there they are the entries' signs, the same test without the
        # eigensolver (a parameter study builds a section per case: 10 us instead of 60 us), and an
        # exact one: LAPACK scales a matrix of norm above ~6.7e145 and then loses entries 1e-162
        # times smaller (tests/test_sweep_shortcuts.py).
        if self.C_full is None:
            d = [float(x) for x in (self.GA1, self.GA2, self.EA, self.EI1, self.EI2, self.GJ)]
            finite, symmetric = all(math.isfinite(x) for x in d), True
            definite = finite and min(d) > 0.0
        else:
            C = self.C
            finite = bool(np.all(np.isfinite(C)))
            symmetric = finite and bool(np.allclose(C, C.T, rtol=1e-12, atol=0.0))
            definite = symmetric and np.linalg.eigvalsh(C).min() > 0.0
        if not finite:
            raise ValueError(f"section {self.name!r}: stiffness must be finite")
        if not symmetric:
            raise ValueError(f"section {self.name!r}: stiffness matrix C must be symmetric")
        if not definite:
            raise ValueError(
                f"section {self.name!r}: stiffness must be positive definite "
                "(EA, GA1, GA2, EI1, EI2 and GJ all > 0)"
            )
        if not (np.isfinite(self.rhoA) and self.rhoA >= 0.0):
            raise ValueError(f"section {self.name!r}: rhoA must be >= 0 and finite")
        r = np.asarray(self.rhoI, dtype=float)
        if r.ndim == 0 or r.shape == (3,):  # diag(r, r, 2 r) or diag(r): the entries' signs
            ok = bool(np.all(np.isfinite(r)) and np.all(r >= 0.0))
        else:
            J = self.inertia
            ok = bool(np.all(np.isfinite(J)) and np.allclose(J, J.T) and np.linalg.eigvalsh(J).min() >= 0)
        if not ok:
            raise ValueError(f"section {self.name!r}: rhoI must be symmetric positive semi-definite")

    @property
    def C(self) -> np.ndarray:
        """The 6x6 stiffness matrix in the section frame."""
        if self.C_full is not None:
            return np.array(self.C_full, dtype=float).reshape(6, 6)
        return np.diag([self.GA1, self.GA2, self.EA, self.EI1, self.EI2, self.GJ]).astype(float)

    @property
    def inertia(self) -> np.ndarray:
        """The 3x3 rotational inertia per unit length ``rhoI`` in the section frame."""
        r = np.asarray(self.rhoI, dtype=float)
        if r.ndim == 0:
            return np.diag([r, r, 2.0 * r])
        if r.shape == (3,):
            return np.diag(r)
        return r.reshape(3, 3)

    @classmethod
    def from_material(cls, E, G, A, I1, I2, J, rho=0.0, k1=1.0, k2=1.0, name=""):
        """Section of a homogeneous material: Young's modulus E, shear modulus G, area A, second
        moments I1, I2 about t1, t2, torsion constant J, density rho and shear factors k1, k2."""
        return cls(EA=E * A, GA1=k1 * G * A, GA2=k2 * G * A, EI1=E * I1, EI2=E * I2, GJ=G * J,
                   rhoA=rho * A, rhoI=(rho * I1, rho * I2, rho * (I1 + I2)), name=name)
