"""The paper's reduced model, built from the layout and its parameters (never from MuJoCo).

Generalized coordinates are the joint angles of the MJCF model (members absolute, planets
relative to their carrier), so the analytic answer and MuJoCo's can be compared member by member.

For a topology (the set of closed clutches) the constraint Jacobian Phi stacks every gear mesh and
every closed lock; with redundant meshes (three planets per set) its rank is less than its row
count, so complements are taken with a rank-revealing factorization. Across a topology change
the general impulse-momentum relation in the new topology is

    T^T M (v+ - v-) = T^T iota,   v+ = T w+   =>   v+ = T (T^T M T)^-1 T^T (M v- + iota),

with iota the impulse of the applied forces. It does not depend on which complement T is used.
When v- is admissible in the new topology (v- = T w-) it reduces to the paper's Eq. (11),
dw = I0^-1 T^T iota with I0 = T^T M T.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import scipy.linalg

from twin.model.couplings import expand_rows, planet_bodies
from twin.model.layout import Layout, Params

RANK_RTOL = 1e-10  # singular values below this fraction of the largest count as zero
# an independent-coordinate choice must leave the dependent columns this fraction of Phi's smallest
# nonzero singular value; every shipped layout's choice keeps 0.12 or more (docs/paper.md)
CHOICE_RTOL = 1e-2


@dataclass(frozen=True)
class Topology:
    """Constraint rows of one set of closed clutches."""

    name: str
    closed: tuple[str, ...]
    phi: np.ndarray              # (rows, n) constraint Jacobian
    row_names: tuple[str, ...]   # mesh and lock names, as the MJCF equalities are named

    @property
    def rank(self) -> int:
        return matrix_rank(self.phi)


@dataclass(frozen=True)
class ReducedModel:
    """Mass matrix and constraints of a layout in joint coordinates."""

    layout: Layout
    params: Params
    coords: tuple[str, ...]      # joint names, in the order of the vectors here
    M: np.ndarray

    def index(self, name: str) -> int:
        return self.coords.index(name)

    def unit(self, name: str) -> np.ndarray:
        e = np.zeros(len(self.coords))
        e[self.index(name)] = 1.0
        return e

    # ----- topology -------------------------------------------------------------------------
    def mesh_rows(self) -> tuple[list[np.ndarray], list[str]]:
        """Every coupling row of every gear set (twin.model.couplings), named as the MJCF equalities."""
        rows, names = [], []
        for r in expand_rows(self.layout.sets, self.params):
            row = np.zeros(len(self.coords))
            for coord, value, _ in r.coefs:
                row[self.index(coord)] += value
            rows.append(row)
            names.append(f"mesh_{r.name}")
        return rows, names

    def clutch_row(self, clutch: str) -> np.ndarray:
        c = self.layout.clutch(clutch)
        return sum(coef * self.unit(m) for m, coef in c.direction().items())

    def shaft_rows(self) -> tuple[list[np.ndarray], list[str]]:
        """w_a - w_b = 0 of every compliant shaft, as the kinematics see it (rigid in a steady state)."""
        rows = [self.unit(s.a) - self.unit(s.b) for s in self.layout.shafts]
        return rows, [s.tendon() for s in self.layout.shafts]

    def topology(self, gear_or_clutches: str | Iterable[str], *, rigid_shafts: bool = False) -> Topology:
        """The topology of a named gear, or of an explicit collection of closed clutches. The
        compliant shafts are free (their twist a coordinate of its own) unless ``rigid_shafts``:
        the gear's kinematics, its ratio and its steady state, take them rigid."""
        if isinstance(gear_or_clutches, str):
            name, closed = gear_or_clutches, tuple(self.layout.gears[gear_or_clutches])
        else:
            closed = tuple(gear_or_clutches)
            name = "+".join(closed) if closed else "open"
        rows, names = self.mesh_rows()
        if rigid_shafts:
            more, more_names = self.shaft_rows()
            rows, names = rows + more, names + more_names
        for c in closed:
            rows.append(self.clutch_row(c))
            names.append(c)
        return Topology(name, closed, np.array(rows).reshape(len(rows), len(self.coords)), tuple(names))

    def gear_dof(self, gear: str) -> int:
        """Degrees of freedom of a gear with its shafts rigid (1 for a gear with a ratio)."""
        return self.complement(self.topology(gear, rigid_shafts=True)).shape[1]

    # ----- quantities of the paper ------------------------------------------------------------
    def complement(self, topo: Topology, method: str = "svd") -> np.ndarray:
        """An orthogonal complement T of Phi (Phi T = 0, full column rank).

        ``svd`` and ``qr`` give orthonormal columns; ``independent`` gives the paper's form, the
        identity on the independent coordinates chosen by :meth:`independent_coords`."""
        if method == "svd":
            return nullspace_svd(topo.phi)
        if method == "qr":
            return nullspace_qr(topo.phi)
        if method == "independent":
            return independent_complement(topo.phi, self.independent_coords(topo))
        raise ValueError(f"method: expected 'svd', 'qr' or 'independent', got {method!r}")

    def independent_coords(self, topo: Topology) -> tuple[int, ...]:
        """Independent coordinates as the paper picks them: rings first, then the output, then the
        input; planets are always dependent (their spins follow from the meshes)."""
        order = [c.member for c in self.layout.clutches] + [self.layout.output, self.layout.input]
        order += [m for m in self.layout.member_names if m not in order]
        return choose_independent(topo.phi, [self.index(m) for m in dict.fromkeys(order)])

    def I0(self, T: np.ndarray) -> np.ndarray:
        return T.T @ self.M @ T

    def gear_ratio(self, gear: str) -> float:
        """Input speed over output speed in a one-degree-of-freedom gear (shafts rigid)."""
        T = self.complement(self.topology(gear, rigid_shafts=True))
        if T.shape[1] != 1:
            raise ValueError(f"gear {gear!r} has {T.shape[1]} degrees of freedom; a ratio needs one")
        return float(T[self.index(self.layout.input), 0] / T[self.index(self.layout.output), 0])

    def steady_velocity(self, gear: str, input_speed: float) -> np.ndarray:
        """All joint velocities in a one-DOF gear with the input at ``input_speed`` (rad/s), shafts rigid."""
        T = self.complement(self.topology(gear, rigid_shafts=True))
        if T.shape[1] != 1:
            raise ValueError(f"gear {gear!r} has {T.shape[1]} degrees of freedom; a steady state needs one")
        return T[:, 0] * (input_speed / T[self.index(self.layout.input), 0])

    def accelerations_and_forces(self, topo: Topology, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solve M a = f + Phi^T mu, Phi a = 0 (constant Phi): accelerations a and the constraint
        force mu of every row. Rows that are redundant share their force; a lock row is never
        redundant with the meshes, so each lock's force is unique."""
        n = len(self.coords)
        k = topo.phi.shape[0]
        kkt = np.block([[self.M, -topo.phi.T], [topo.phi, np.zeros((k, k))]])
        sol = np.linalg.lstsq(kkt, np.concatenate([f, np.zeros(k)]), rcond=None)[0]
        return sol[:n], sol[n:]

    def holding_torque(self, topo: Topology, f: np.ndarray) -> dict[str, float]:
        """Torque each closed clutch applies to its slip coordinate (N m) under applied forces f.

        This is the paper's static clutch torque, Eqs. (18)-(19), derived afresh: the lock's
        Lagrange multiplier. In a steady gear it equals minus the axial torque of everything else
        acting on the gearbox (the housing balance), which :func:`housing_balance` checks."""
        _, mu = self.accelerations_and_forces(topo, f)
        return {c: float(mu[topo.row_names.index(c)]) for c in topo.closed}

    def rigid_rotation(self) -> np.ndarray:
        """Generalized velocity of the whole gearbox turning as one body (planets still on their
        carriers): angular momentum about the axis is this vector dotted with M v."""
        u = np.zeros(len(self.coords))
        for m in self.layout.member_names:
            u[self.index(m)] = 1.0
        return u

    def housing_balance(self, topo: Topology, f: np.ndarray, a: np.ndarray) -> float:
        """Sum of the clutch torques on the gearbox from the balance of angular momentum about
        the axis: sum tau_clutch = u^T M a - u^T f (brakes only react on the housing)."""
        u = self.rigid_rotation()
        return float(u @ self.M @ a - u @ f)

    def jump(self, topo: Topology, v_minus: np.ndarray, impulse: np.ndarray, method: str = "svd") -> np.ndarray:
        """Post-event velocity by the general impulse-momentum form (any v-)."""
        return jump_general(self.complement(topo, method), self.M, v_minus, impulse)

    def reduced_coordinates(self, T: np.ndarray, v: np.ndarray) -> np.ndarray:
        """w with T w closest to v in the kinetic-energy metric (exact when v is admissible)."""
        I0 = self.I0(T)
        return np.linalg.solve(I0, T.T @ self.M @ v)


def matrix_rank(a: np.ndarray) -> int:
    if a.size == 0:
        return 0
    s = np.linalg.svd(a, compute_uv=False)
    return int(np.sum(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0


def nullspace_svd(phi: np.ndarray) -> np.ndarray:
    n = phi.shape[1]
    if phi.shape[0] == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(phi)
    r = int(np.sum(s > RANK_RTOL * s[0])) if s.size else 0
    return vt[r:].T.copy()


def nullspace_qr(phi: np.ndarray) -> np.ndarray:
    """Null space from a column-pivoted QR of Phi^T (the paper's choice, Ref. [37])."""
    n = phi.shape[1]
    if phi.shape[0] == 0:
        return np.eye(n)
    q, r, _ = scipy.linalg.qr(phi.T, pivoting=True)
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > RANK_RTOL * d[0])) if d.size and d[0] > 0 else 0
    return q[:, rank:].copy()


def choose_independent(phi: np.ndarray, preferred: Sequence[int]) -> tuple[int, ...]:
    """Independent coordinates, taken greedily in ``preferred`` order (then the rest): a
    coordinate is independent if the dependent ones can still absorb every constraint, and
    absorb it well: their columns keep CHOICE_RTOL of Phi's smallest nonzero singular value.
    (Two rings of sets with equal ratios are tied in neutral; taking both as independent
    leaves a dependent block singular to roundoff and T = -Phi_d^+ Phi_i ill-conditioned.)
    If no choice is that well conditioned, the rank alone decides."""
    n = phi.shape[1]
    rank = matrix_rank(phi)
    order = list(dict.fromkeys(list(preferred) + list(range(n))))
    floor = CHOICE_RTOL * _singular(phi, rank)
    for well_conditioned in (True, False):
        independent: list[int] = []
        for j in order:
            if len(independent) == n - rank:
                break
            trial = [i for i in range(n) if i not in independent and i != j]
            absorbs = matrix_rank(phi[:, trial]) == rank
            if absorbs and (not well_conditioned or _singular(phi[:, trial], rank) >= floor):
                independent.append(j)
        if len(independent) == n - rank:
            break
    return tuple(sorted(independent, key=order.index))


def _singular(a: np.ndarray, k: int) -> float:
    """The k-th largest singular value (k >= 1); inf for k = 0 (no constraint to absorb)."""
    if k == 0:
        return np.inf
    return float(np.linalg.svd(a, compute_uv=False)[k - 1])


def independent_complement(phi: np.ndarray, independent: Sequence[int]) -> np.ndarray:
    """T = [-Phi_d^+ Phi_i ; I]: the identity on the independent coordinates."""
    n = phi.shape[1]
    independent = list(independent)
    dependent = [i for i in range(n) if i not in independent]
    T = np.zeros((n, len(independent)))
    T[independent, range(len(independent))] = 1.0
    if dependent and phi.shape[0]:
        T[dependent] = -np.linalg.lstsq(phi[:, dependent], phi[:, independent], rcond=None)[0]
    return T


def jump_general(T: np.ndarray, M: np.ndarray, v_minus: np.ndarray, impulse: np.ndarray) -> np.ndarray:
    """v+ = T (T^T M T)^-1 T^T (M v- + iota); v+ = 0 when the new topology has no freedom."""
    if T.shape[1] == 0:
        return np.zeros_like(v_minus)
    I0 = T.T @ M @ T
    return T @ np.linalg.solve(I0, T.T @ (M @ v_minus + impulse))


def jump_eq11(T: np.ndarray, M: np.ndarray, impulse: np.ndarray) -> np.ndarray:
    """The paper's Eq. (11): dw = I0^-1 T^T iota (valid when v- is admissible in the new topology)."""
    I0 = T.T @ M @ T
    return np.linalg.solve(I0, T.T @ impulse)


def build_reduced(layout: Layout, params: Params) -> ReducedModel:
    """M in joint coordinates from the parameters: members' inertias on the diagonal (the vehicle's
    m r^2 + J_w on the output's); each planet
    of spin inertia I_p and mass m_p at its centre radius R (r_s + r_p for a simple set) adds
    I_p + m_p R^2 to its carrier and couples the carrier to its relative spin by I_p (its absolute
    speed is w_c + w_p)."""
    coords = list(layout.member_names)
    bodies = planet_bodies(layout.sets, params)
    coords += [b for _, _, b in bodies]
    idx = {c: i for i, c in enumerate(coords)}
    M = np.zeros((len(coords), len(coords)))
    for m in layout.members:
        M[idx[m.name], idx[m.name]] += sum(params[g.inertia] for g in m.gears)
    if layout.vehicle is not None:   # m r^2 + J_w at the wheels (twin.model.vehicle)
        M[idx[layout.output], idx[layout.output]] += layout.vehicle.inertia_kg_m2
    placements = {}
    for s, g, b in bodies:
        if (s.name, g.name) not in placements:
            placements[(s.name, g.name)] = s.placement(params)[g.name].radius
        I_p, m_p, R = params[g.I_p], params[g.m_p], placements[(s.name, g.name)]
        c, j = idx[g.carrier], idx[b]
        M[c, c] += I_p + m_p * R**2
        M[c, j] += I_p
        M[j, c] += I_p
        M[j, j] += I_p
    return ReducedModel(layout, params, tuple(coords), M)


def shaft_rates(model: ReducedModel) -> tuple[float, float]:
    """(omega, gamma) of the compliant shafts, rad/s: the fastest twist mode's angular frequency,
    sqrt of the largest eigenvalue of K x = omega^2 M x, and the fastest damping rate, the largest
    of C x = gamma M x, with every clutch open (closing clutches only adds constraints, and
    constraints never raise the largest eigenvalue). Both 0 without shafts."""
    shafts = model.layout.shafts
    if not shafts:
        return 0.0, 0.0
    rows, _ = model.mesh_rows()
    T = nullspace_svd(np.array(rows).reshape(len(rows), len(model.coords)))
    K, C = np.zeros_like(model.M), np.zeros_like(model.M)
    for s in shafts:
        d = model.unit(s.a) - model.unit(s.b)
        K += model.params[s.stiffness] * np.outer(d, d)
        C += (model.params[s.damping] if s.damping else 0.0) * np.outer(d, d)
    M_T = T.T @ model.M @ T
    omega2 = scipy.linalg.eigh(T.T @ K @ T, M_T, eigvals_only=True)
    gamma = scipy.linalg.eigh(T.T @ C @ T, M_T, eigvals_only=True)
    return float(np.sqrt(max(omega2.max(), 0.0))), float(max(gamma.max(), 0.0))


def planet_set_speeds(model: ReducedModel, v: np.ndarray) -> dict[str, np.ndarray]:
    """Absolute spin speed of each planet group (mean over its planets), as in paper Eq. (13)."""
    out = {}
    groups: dict[str, tuple[str, list[str]]] = {}
    for _, g, b in planet_bodies(model.layout.sets, model.params):
        groups.setdefault(g.name, (g.carrier, []))[1].append(b)
    for name, (carrier, names) in groups.items():
        rel = np.mean([v[..., model.index(p)] for p in names], axis=0)
        out[name] = v[..., model.index(carrier)] + rel
    return out


def member_speeds(model: ReducedModel, v: np.ndarray) -> dict[str, np.ndarray]:
    """Speeds of every member and planet set (rad/s), keyed by the names the outputs use."""
    out = {m: v[..., model.index(m)] for m in model.layout.member_names}
    out.update(planet_set_speeds(model, v))
    return out


# ----- the paper's own four-coordinate formulation (Eqs. 20-21) ------------------------------
@dataclass(frozen=True)
class WillisModel:
    """Members only, planets eliminated: q = [members], M = diag(member inertias) as in Eq. (20),
    one Willis row per planetary set (Eq. 12)."""

    coords: tuple[str, ...]
    M: np.ndarray
    willis: np.ndarray         # (n_sets, n) rows of Eq. (12)
    willis_ring: tuple[int, ...]  # the ring column of each row


def build_willis(layout: Layout, params: Params) -> WillisModel:
    coords = layout.member_names
    idx = {c: i for i, c in enumerate(coords)}
    M = np.diag([sum(params[g.inertia] for g in m.gears) for m in layout.members])
    rows, rings = [], []
    for s in layout.pgs:
        r_s, r_r = params[s.r_s], params[s.r_r]
        row = np.zeros(len(coords))
        row[idx[s.sun]] += r_s
        row[idx[s.carrier]] -= r_s + r_r
        row[idx[s.ring]] += r_r
        rows.append(row)
        rings.append(idx[s.ring])
    return WillisModel(tuple(coords), M, np.array(rows), tuple(rings))


def willis_phi(layout: Layout, wm: WillisModel, closed: Iterable[str], *, as_printed: bool) -> np.ndarray:
    """Phi of a topology in the four coordinates.

    ``as_printed=False``: the Willis rows plus one lock row per closed clutch (physical).
    ``as_printed=True``: the paper's Eq. (20), where a grounded ring's column is zeroed in its
    Willis row and no lock row is added; the grounded ring is then left unconstrained, which is
    why the T of Eq. (21) has a second column [0 0 0 1]."""
    idx = {c: i for i, c in enumerate(wm.coords)}
    phi = wm.willis.copy()
    lock_rows = []
    for cname in closed:
        c = layout.clutch(cname)
        if as_printed:
            if c.kind != "brake":
                raise ValueError("the printed form of Eq. (20) only covers ring brakes")
            phi[:, idx[c.member]] = 0.0
        else:
            row = np.zeros(len(wm.coords))
            for m, coef in c.direction().items():
                row[idx[m]] = coef
            lock_rows.append(row)
    return np.vstack([phi] + lock_rows) if lock_rows else phi
