"""Which drives' Coulomb friction can hunt against a loop: the multivariable describing-function test.

m drives with Coulomb friction f_i = F_i sign(v_i) (opposing the motion) see the rest of the
closed loop as the linear map H(jω) from torques acting on the drives (in the sense of their
coordinates) to the drives' velocities: v = −H f. Each relay's fundamental is
(4F_i/π) e^{jφ_i}, in phase with its own velocity A_i e^{jφ_i} (Gelb & Vander Velde 1968, ch. 2;
:mod:`compliantctl.analysis.describing_function`). With G = H diag(F) (velocity per unit relay
[rad/s]) and w = (4/π) diag(F) u, |u_i| = 1, the balance v = −H w reads

.. math::

    (4/\\pi)\\, G(j\\omega)\\, u = -v, \\qquad v_i = A_i e^{j\\varphi_i}, \\quad u_i = e^{j\\varphi_i},

so a cycle sits where G has a negative real eigenvalue μ whose eigenvector has components of equal
magnitude, with every A_i = 4|μ|/π. Three tests follow, from the strictest to the most specific:

- **Passivity** (sufficient for no balance at ω): if He H = (H + Hᴴ)/2 ⪰ 0 then for every
  positive diagonal N (the relays' gains) no −1 eigenvalue of H N exists: with w = N v,
  wᴴv = Σ n_i |v_i|² > 0 while wᴴv = −wᴴHw has a real part ≤ 0. The frequencies where the
  smallest eigenvalue of He H is negative are the loop's *active band* (energy fed into the
  drives' motion), the only place where a cycle can sit.
- **Eigenloci** of G(jω): their crossings of the negative real axis, with the eigenvector as the
  predicted pattern of the motion (the multivariable Nyquist picture; exact for equal-magnitude
  eigenvectors, a guess to refine with :func:`friction_limit_cycle` otherwise:
  :meth:`RelayCrossing.balance_guess`).
- **Channels and groups**: the scalar loop of one drive alone, g = F_i H_ii, and of a group of
  drives moved together with torques in a fixed pattern e (signs), the quotient
  g_e = eᵀ G e / eᵀe (for two equal drives with H = [[g, c], [c, g]] and e = (1, 1): F (g + c),
  the "common mode"); a crossing predicts the amplitude 4|g|/π.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._readonly import freeze_arrays
from ..errors import ParameterError

__all__ = ["RelayCrossing", "FrictionLoopTest", "friction_loop_test", "pair_directions"]


@dataclass(frozen=True, eq=False)
class RelayCrossing:
    """One negative-real crossing of a friction loop, and the relay cycle it predicts.

    Attributes
    ----------
    name : str
        The channel (``"theta_m_r_knee"``), the group (``"theta_m_a+theta_m_b"``) or the eigenlocus
        (``"eigenlocus 3"``) that crosses.
    frequency : float
        ω of the crossing [rad/s] (interpolated linearly between the grid's points).
    gain : float
        |g| at the crossing [rad/s]: the velocity per unit relay (H times F), so that the
        predicted amplitude is 4|g|/π.
    direction : ndarray of complex, shape (m,)
        The velocity pattern over all m channels, largest component 1 (a channel: a unit vector;
        a group: its sign pattern; an eigenlocus: its eigenvector at the nearest grid point).
    amplitudes : ndarray, shape (m,)
        Predicted velocity amplitude of each channel's fundamental [rad/s]: 4|g|/π × |direction|.
    """

    name: str
    frequency: float
    gain: float
    direction: np.ndarray
    amplitudes: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def frequency_hz(self) -> float:
        """ω / 2π [Hz] (display only)."""
        return self.frequency / (2 * math.pi)

    @property
    def amplitude(self) -> float:
        """The largest predicted velocity amplitude 4|g|/π [rad/s]."""
        return 4.0 * self.gain / math.pi

    def balance_guess(self, channels: Sequence[int] | None = None) -> dict:
        """Starting values for :func:`compliantctl.analysis.friction_limit_cycle` on ``channels``.

        Parameters
        ----------
        channels : sequence of int, optional
            The channels kept (default: those whose predicted amplitude exceeds 1 % of the largest).

        Returns
        -------
        dict
            ``frequency_guess`` [rad/s], ``amplitude_guess`` [rad/s] and ``phase_guess`` [rad] (the
            first kept channel's 0), and ``channels`` (the indices kept).
        """
        amp = np.asarray(self.amplitudes)
        keep = (np.flatnonzero(amp > 0.01 * amp.max()) if channels is None else np.asarray(channels, dtype=int))
        phase = np.angle(np.asarray(self.direction)[keep])
        return {"frequency_guess": self.frequency, "amplitude_guess": amp[keep],
                "phase_guess": np.angle(np.exp(1j * (phase - phase[0]))), "channels": tuple(int(k) for k in keep)}


@dataclass(frozen=True, eq=False)
class FrictionLoopTest:
    """The describing-function test of m friction channels closed through a linear loop.

    Attributes
    ----------
    channels : tuple of str
        The m drive channels (velocity names), in the order of H's rows and columns.
    coulomb_torques : ndarray, shape (m,)
        F_i [N·m] (or N for a linear drive).
    frequencies : ndarray, shape (nw,)
        The grid [rad/s].
    hermitian_floor : ndarray, shape (nw,)
        Smallest eigenvalue of He H(jω) = (H + Hᴴ)/2 [rad/s per N·m]; negative where the loop is
        active at the drives (:attr:`active_band`).
    channel_crossings, group_crossings, eigenlocus_crossings : tuple of RelayCrossing
        The negative-real crossings of each drive alone, of each group direction, of each
        eigenlocus of G = H diag(F).
    """

    channels: tuple[str, ...]
    coulomb_torques: np.ndarray
    frequencies: np.ndarray
    hermitian_floor: np.ndarray
    channel_crossings: tuple[RelayCrossing, ...]
    group_crossings: tuple[RelayCrossing, ...]
    eigenlocus_crossings: tuple[RelayCrossing, ...]

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def passive(self) -> bool:
        """He H(jω) ⪰ 0 on the whole grid: no relay balance anywhere (sufficient condition)."""
        return bool(np.all(self.hermitian_floor >= 0.0))

    @property
    def active_band(self) -> np.ndarray:
        """The grid's frequencies [rad/s] where He H is not positive semidefinite, shape (k,)."""
        return self.frequencies[self.hermitian_floor < 0.0]

    @property
    def crossings(self) -> tuple[RelayCrossing, ...]:
        """Every crossing, largest predicted amplitude first."""
        every = self.channel_crossings + self.group_crossings + self.eigenlocus_crossings
        return tuple(sorted(every, key=lambda c: -c.gain))

    @property
    def largest_amplitude(self) -> float:
        """The largest predicted cycle amplitude 4|g|/π over every crossing [rad/s]; 0 when none crosses."""
        return max((c.amplitude for c in self.crossings), default=0.0)


def pair_directions(channels: Sequence[str]) -> dict[str, np.ndarray]:
    """Every pair of channels moved together, in phase (``a+b``) and in opposition (``a-b``).

    Parameters
    ----------
    channels : sequence of str
        The m channel names.

    Returns
    -------
    dict of str to ndarray
        m(m − 1) sign patterns of shape (m,), entries 0, 1 and −1.
    """
    m = len(channels)
    out = {}
    for i, j in combinations(range(m), 2):
        for sign, op in ((1.0, "+"), (-1.0, "-")):
            e = np.zeros(m)
            e[i], e[j] = 1.0, sign
            out[f"{channels[i]}{op}{channels[j]}"] = e
    return out


def _negative_real_crossings(omega: np.ndarray, g: np.ndarray) -> list[tuple[float, complex, int]]:
    """(ω, g, nearest index) where g's imaginary part changes sign with a negative real part, interpolated."""
    out = []
    im, re = g.imag, g.real
    for k in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        t = im[k] / (im[k] - im[k + 1])
        value = g[k] + t * (g[k + 1] - g[k])
        if value.real < 0 and (re[k] < 0 or re[k + 1] < 0):
            out.append((float(omega[k] + t * (omega[k + 1] - omega[k])), complex(value.real, 0.0), int(k + (t > 0.5))))
    return out


def _tracked_eigen(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (nw, m) and eigenvectors (nw, m, m) of g, each eigenvalue followed along the grid.

    At each point the eigenvalues are matched to the previous point's by the assignment of least total
    distance (a fine grid keeps the loci apart)."""
    lam, vec = np.linalg.eig(g)
    for n in range(1, lam.shape[0]):
        cost = np.abs(lam[n][None, :] - lam[n - 1][:, None])
        _, order = linear_sum_assignment(cost)
        lam[n], vec[n] = lam[n][order], vec[n][:, order]
    return lam, vec


def _unit_max(v: np.ndarray) -> np.ndarray:
    """v scaled so that its largest component is 1 (real, positive)."""
    k = int(np.argmax(np.abs(v)))
    return v / v[k]


def friction_loop_test(omega: Sequence[float], response: np.ndarray, coulomb_torques: Sequence[float], *,
                       channels: Sequence[str] | None = None,
                       groups: Mapping[str, Sequence[float]] | None = None) -> FrictionLoopTest:
    """Passivity, eigenloci, channels and groups of a friction loop H(jω) (module docstring).

    Parameters
    ----------
    omega : sequence of float
        Increasing angular frequencies [rad/s], shape (nw,), fine enough to follow the eigenloci
        (a few hundred points per decade).
    response : ndarray of complex, shape (nw, m, m)
        H(jω): velocity of drive i [rad/s] per torque on drive j [N·m] in the sense of its
        coordinate, the loop closed (e.g. :func:`compliantctl.synthesis.loop_analysis.command_disturbance_response`
        divided by the torque per unit command).
    coulomb_torques : sequence of float
        F_i [N·m] (> 0), shape (m,).
    channels : sequence of str, optional
        Names of the m channels (default ``"0"`` … ``"m-1"``).
    groups : mapping of str to sequence of float, optional
        Named directions e (shape (m,)) whose quotient eᵀ G e / eᵀ e is tested; default every pair,
        in phase and in opposition (:func:`pair_directions`).

    Returns
    -------
    FrictionLoopTest

    Raises
    ------
    ParameterError
        A grid that is not increasing and positive, a response of another shape, Coulomb torques
        that are not positive, or a group of another length.

    Examples
    --------
    One mass (J = 1 kg m²) under PD + integral control: passive above sqrt(Ki/Kd), no crossing.

    >>> w = np.logspace(-2, 2, 400)
    >>> s = 1j * w
    >>> h = (s * s / (s ** 3 + 2 * s * s + 4 * s + 1))[:, None, None]   # Kd = 2, Kp = 4, Ki = 1
    >>> result = friction_loop_test(w, h, [1.0])
    >>> result.crossings, round(float(result.active_band.max()), 2)    # below sqrt(Ki/Kd) = 0.707 rad/s
    ((), 0.7)
    """
    w = np.asarray(omega, dtype=float).reshape(-1)
    if w.size < 2 or np.any(~np.isfinite(w)) or w[0] <= 0 or np.any(np.diff(w) <= 0):
        raise ParameterError(f"friction loop test: expected at least two increasing positive frequencies [rad/s], "
                             f"got {w.size} from {w[:1]} to {w[-1:]}")
    fc = np.asarray(coulomb_torques, dtype=float).reshape(-1)
    m = fc.size
    if m == 0 or np.any(~np.isfinite(fc)) or np.any(fc <= 0):
        raise ParameterError(f"friction loop test: expected positive Coulomb torques [N m], got {coulomb_torques!r}")
    h = np.asarray(response, dtype=complex)
    if h.shape != (w.size, m, m) or not np.all(np.isfinite(h)):
        raise ParameterError(f"friction loop test: expected a finite response of shape ({w.size}, {m}, {m}) "
                             f"(frequencies, drives, drives), got {h.shape}")
    names = tuple(str(c) for c in channels) if channels is not None else tuple(str(i) for i in range(m))
    if len(names) != m:
        raise ParameterError(f"friction loop test: {len(names)} channel names for {m} channels")
    directions = pair_directions(names) if groups is None else {k: np.asarray(v, dtype=float) for k, v in groups.items()}
    for key, e in directions.items():
        if e.shape != (m,) or not np.any(e) or not np.all(np.isfinite(e)):
            raise ParameterError(f"friction loop test: group {key!r} must be a nonzero direction of {m} numbers, got {e}")

    floor = np.linalg.eigvalsh(0.5 * (h + np.conj(np.swapaxes(h, 1, 2))))[:, 0]
    g = h * fc[None, None, :]   # velocity per unit relay

    def crossing(name: str, values: np.ndarray, direction_at) -> list[RelayCrossing]:
        found = []
        for freq, value, k in _negative_real_crossings(w, values):
            d = direction_at(k)
            found.append(RelayCrossing(name=name, frequency=freq, gain=abs(value), direction=d,
                                       amplitudes=4.0 * abs(value) / math.pi * np.abs(d)))
        return found

    unit = np.eye(m, dtype=complex)
    channel = [c for i in range(m) for c in crossing(names[i], g[:, i, i], lambda k, i=i: unit[i])]
    group = []
    for key, e in directions.items():
        quotient = np.einsum("i,nij,j->n", e, g, e) / float(e @ e)
        group += crossing(key, quotient, lambda k, e=e: _unit_max(e.astype(complex)))
    lam, vec = _tracked_eigen(g)
    eigen = [c for r in range(m) for c in crossing(f"eigenlocus {r}", lam[:, r], lambda k, r=r: _unit_max(vec[k][:, r]))]
    return FrictionLoopTest(channels=names, coulomb_torques=fc, frequencies=w, hermitian_floor=floor,
                            channel_crossings=tuple(channel), group_crossings=tuple(group),
                            eigenlocus_crossings=tuple(eigen))
