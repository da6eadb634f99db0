"""CasADi + IPOPT baseline for fbswarm's local planner, on the same planning problem.

What is compared
    The ``cartesian`` task (DESIGN §3) on the default robot, in the joint family with free final
    angles (DESIGN §2 item 3, §5): decision x = (θf_1..θf_n, c_11..c_1K, c_21..c_2K, ...),
    θ_i(τ) = α1_i sin u_i(τ) + α2_i, u_i = u0_i + (uf_i − u0_i) s(τ) + Σ_k c_ik b_k(τ).
    Constraints: end-effector position and attitude (vector part of q_target⁻¹ ⊗ q_ee) at t_f
    equal the target; joint rate limits; the box of fbswarm's local stage (``--box local``, the
    default: ``prob.core.nlp_bounds``, the search box with the shape coefficients' half-widths
    scaled as the local solves have them) or its swarm's search box (``--box swarm``; on the
    spline family of 16 segments the swarm box holds IPOPT at 11.62° where the local box lets it
    reach 10.17°). Objectives: ``final``
    (½‖vec Q(t_f)‖², eq 4) and ``peak`` (min z with φ(t_k) ≤ z at every integration node and
    φ(t_f) ≤ 1e-4°, φ = 2 atan2(‖vec Q‖, |w|)). IPOPT (exact Hessian by CasADi's AD) is started
    from fbswarm's own multistart points (``multistart_starts(starts, seed)``), and the result is
    set beside ``fb.plan(method="local")`` and the default hybrid ``fb.plan``. Every plan, from
    either side, is then judged by fbswarm's checks: ``prob.feasibility`` (exact rate peaks,
    end-effector error), ``prob.terms`` (final rotation) and a fine fbswarm rollout (peak φ).
    ``--path spline --segments M``: the same over fbswarm's spline family (``family="spline"``,
    M uniform segments, default 8): the b_k become the M − 1 quintic B-splines N_j per joint of
    src/trajectory/spline.rs, evaluated here by Cox–de Boor at the (fixed) Gauss and rate nodes,
    so u is a linear map of the coefficients; same starts, same judging.
    ``--path free --segments N``: IPOPT over free joint paths (below, default N = 30), which no
    fbswarm family holds; started from the straight path and perturbed ones, each result
    judged by an independent dense check instead (fbswarm's checks need one of its families).
    ``--side``: the default task, ``peak``, no clearance: IPOPT on the free path (N), the spline
    family (M = 8, 16) and the joint family (K = 4), beside ``fb.plan`` on the same spline and
    joint-family problems, in one table.

The free path
    θ(τ) is piecewise quintic Hermite on N uniform segments of τ (h = 1/N): on segment j,
    θ(τ_j + h s) = Σ_m H_m(s) z_m with z = (θ_j, hθ'_j, h²θ''_j, θ_{j+1}, hθ'_{j+1}, h²θ''_{j+1}),
    so θ, θ', θ'' are continuous at the knots (the third derivative jumps there). The decision
    variables are θ, θ', θ'' per joint at the N − 1 interior knots (θ' and θ'' in units of
    θ̇max·t_f and θ̈max·t_f², so the knots' rate limits are bounds |·| <= 1), and the final angles
    θf (free, as in the family mode); θ(0) = θ0 and θ' = θ'' = 0 at both ends are fixed. Joint
    limits are bounds at the knots plus ceil(``--grid``/N) samples inside each segment, the rate
    limits likewise (``--free-rates hull`` imposes all three on the Bernstein coefficients of θ,
    θ', θ'' per segment instead, which bounds the whole curve). Attitude by multiple shooting: a
    quaternion Q_j per segment end is a variable, ``--per-segment`` (default 2) Magnus-6 steps
    from Q_{j−1} give the segment's step ends, and the last must equal Q_j (4N equalities; the
    segments are one SX function, mapped). ``peak``: min y with ‖vec Q_k‖² <= y at every step end
    and the final limit as a box, as in the family mode. Starts: the straight path
    θ0 + (θf − θ0) s(τ) (a quintic, exact in the family) and ``--free-starts`` − 1 ones perturbed
    by two random monomial shape terms per joint (``--perturb`` rad), their Q by a forward sweep.
    The dense check (``dense_free_check``) rolls the resulting θ(τ) out again with a numpy
    Magnus-6 of ``--dense-per-segment`` (40) steps per segment on fbswarm's own momentum map
    (``fb.base_twist``), places the base by the fixed system CoM and takes the end-effector pose
    from ``fb.kinematics``; rates and joint limits on 100 samples per segment. Its verdict
    ``feas``: fbswarm's tolerances (pose 1e-6 m / rad, rates 1e-9 relative on those samples, the
    final limit + 1e-9 rad) and the joint limits within 1e-7 rad (IPOPT's bound relaxation). (``--check``: fbswarm's straight path written as knots, N = 30, ends within
    1.5e-13 of fbswarm's 4000-step rollout, in the NLP's 60 steps and in the dense check.)

How the physics is written (independently of fbswarm's Rust code; only the robot's numbers are
read, from ``fb.Robot.default().to_dict()``)
    Standard DH forward kinematics in the base frame (mount · Π RotZ(θ_k) TransZ(d_k) TransX(a_k)
    RotX(α_k) · tool), the end-effector quaternion as the product of the elementary quaternions.
    Zero momentum in the base frame: eliminating v0 from P = 0 gives
    (H_ωω + [c]×²/M) ω0 = −(H_ωθ θ̇ − c × (J_T θ̇)/M), with c = Σ m_k ρ_k, J_T θ̇ = Σ m_k ρ̇_k,
    H_ωω = I0 + Σ (R_k I_k R_kᵀ − m_k [ρ_k]×²) and H_ωθ θ̇ = Σ (m_k ρ_k × ρ̇_k + R_k I_k R_kᵀ ω_k)
    (a 3×3 solve). Base position from the fixed system CoM: r0 = c(θ0)/M − R(Q) c(θ)/M.
    Everything is integrated in τ = t/t_f (the base motion is geometric).

Integrator and grids
    Attitude: the 6th-order Magnus method on 3 Gauss–Legendre nodes per step (Blanes–Casas–Ros
    form, written for dQ/dτ = Q ⊗ (0, ω/2), ω = d(angle)/dτ), Q_{k+1} = Q_k ⊗ exp(Ω_k), so the
    unit norm holds exactly; ``--steps`` fixed steps, default 32 (fbswarm's problem default):
    on the straight path Q(t_f) is within 2.4e-12 of a 4000-step fbswarm rollout and the
    error falls 64× per step doubling (``--check`` prints the study).
    Rate limits |θ̇_i| <= θ̇max, |θ̈_i| <= θ̈max are imposed on ``--grid`` (default 150) uniform
    interior samples of τ (both vanish at τ = 0, 1 by construction). fbswarm imposes them at the
    exact peaks of the closed-form trajectory (roots of the next derivative), so a sampled
    solution can exceed a limit between samples: ``rate exc`` is that excess at the true peaks
    (relative, ``prob.feasibility``) and ``feas`` is fbswarm's verdict (rates within 1e-9
    relative, pose within 1e-6 m / rad, and for ``peak`` the final rotation limit); ``--margin``
    shrinks the sampled limits. The ``peak`` nodes are the 32 Magnus step ends, as fbswarm's;
    every plan's reported peak comes from a fine fbswarm rollout (``--peak-steps``, 2000), its
    final rotation from ``prob.terms``.
    ``peak`` is posed with y = sin²(z/2) (monotone in z on [0, π]): min y, ‖vec Q_k‖² <= y, and
    the final limit as a box on the components of vec Q(t_f), |v_i| <= sin(φmax/2)/√3, in units
    of the limit (a squared-norm form has a vanishing gradient at the limit, and IPOPT relaxes
    bounds by 1e-8·max(1, |bound|)).

Derivatives and timing
    CasADi's AD gives the exact gradient, Jacobian and Lagrangian Hessian (``--hessian lbfgs``
    for IPOPT's quasi-Newton instead): the trajectory samples are one SX function of x, the
    attitude chain an MX graph of SX step functions. IPOPT (MUMPS, tol ``--tol`` 1e-10, at most
    ``--max-iter`` 500 iterations) runs each start to the end, one thread; its time is the sum
    of the solves, the time to build the NLP and its derivatives is printed apart.
    fbswarm's time is ``PlanResult.result.elapsed`` (its local stage: short scouting solves of
    all starts, then the 3 best to convergence; rayon may use both cores).

Usage: python benches/ipopt_compare.py [--objective final|peak|both] [--scenarios default,k4,other]
       [--path family|spline|free] [--segments M|N] [--K K] [--starts 6] [--seed 1] [--margin 0]
       [--clearance C] [--per-start] [--quick] [--check] [--json FILE]
       python benches/ipopt_compare.py --side [--segments N] [--free-starts 4] [--free-rates sampled|hull]
       [--per-segment 2] [--quick]
Scenarios: ``default`` (DESIGN §3, K = 2), ``k4`` (the same task, K = 4) and ``other``
(θ0 = (0.3, 0.2, −0.4, 0.8, 0.2, 0.3, −0.2), target reached by θf = (−0.6, 1.1, 0.5, 1.5, −0.3,
0.6, 0.9) with the base fixed, K = 2), all at t_f = 30 s with fbswarm's default box.
``--clearance`` is passed to fbswarm's problems (default: fbswarm's, 0.05 m; IPOPT models no
clearance, so 0 makes the two sides' problems the same; ``--side`` uses 0). ``--quick``: the
default scenario, 2 starts (IPOPT and fbswarm), 2 free-path starts, no hybrid fb.plan.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import casadi as ca
import numpy as np

import fbswarm as fb

THETA0 = (0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0)
THETAF = (0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4)
SCENARIOS = {  # name: (theta0, thetaf the target is reached by with the base fixed, K)
    "default": (THETA0, THETAF, 2),
    "k4": (THETA0, THETAF, 4),
    "other": ((0.3, 0.2, -0.4, 0.8, 0.2, 0.3, -0.2), (-0.6, 1.1, 0.5, 1.5, -0.3, 0.6, 0.9), 2),
}
TF = 30.0
FINAL_ROTATION_DEG = 1e-4


# ---------------------------------------------------------------- quaternions (scalar first)
def qmul(p, q):
    pw, pv, qw, qv = p[0], p[1:4], q[0], q[1:4]
    return ca.vertcat(pw * qw - ca.dot(pv, qv), pw * qv + qw * pv + ca.cross(pv, qv))


def qconj(q):
    return ca.vertcat(q[0], -q[1:4])


def qrot(q):
    """R(Q): base-frame vectors to the inertial frame."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def qexp(v):
    """exp of the pure quaternion (0, v), with a series near 0 so the derivatives stay finite."""
    a2 = ca.dot(v, v)
    small = a2 < 1e-6
    a = ca.sqrt(ca.fmax(a2, 1e-6))
    cos_s = 1 - a2 / 2 + a2 ** 2 / 24 - a2 ** 3 / 720
    sinc_s = 1 - a2 / 6 + a2 ** 2 / 120 - a2 ** 3 / 5040
    c = ca.if_else(small, cos_s, ca.cos(a))
    s = ca.if_else(small, sinc_s, ca.sin(a) / a)
    return ca.vertcat(c, s * v)


def quat_of_matrix(r):
    """Unit quaternion (w >= 0) of a numeric rotation matrix (Shepperd)."""
    r = np.asarray(r, dtype=float)
    t = np.trace(r)
    if t > 0:
        s = 2 * math.sqrt(1 + t)
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q


def skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def rot_angle(q):
    """φ = 2 atan2(‖vec q‖, |w|) of unit quaternions, rows of a numpy array."""
    q = np.atleast_2d(q)
    return 2 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), np.abs(q[:, 0]))


# ---------------------------------------------------------------- robot model in CasADi
class Arm:
    """The robot's numbers from ``Robot.to_dict()`` and its kinematics and momentum map."""

    def __init__(self, d: dict):
        if d["convention"] != "standard":
            raise SystemExit("this bench writes standard DH only")
        js = d["joints"]
        self.n = len(js)
        self.alpha = [j["alpha"] for j in js]
        self.a = [j["a"] for j in js]
        self.d = [j["d"] for j in js]
        self.offset = [j.get("offset", 0.0) for j in js]
        self.m = [j["link"]["mass"] for j in js]
        self.com = [ca.DM(j["link"]["com"]) for j in js]
        self.inertia = [ca.DM(j["link"]["inertia"]) for j in js]
        self.lo = np.array([j["limits"][0] for j in js])
        self.hi = np.array([j["limits"][1] for j in js])
        self.vmax = np.array([j["max_velocity"] for j in js])
        self.amax = np.array([j["max_acceleration"] for j in js])
        self.m0, self.I0 = d["base"]["mass"], ca.DM(d["base"]["inertia"])
        self.M = self.m0 + sum(self.m)
        self.mount_p, self.mount_R = ca.DM(d["mount"]["position"]), ca.DM(d["mount"]["rotation"])
        self.mount_q = ca.DM(quat_of_matrix(d["mount"]["rotation"]))
        self.tool_p = ca.DM(d["tool"]["position"])
        self.tool_q = ca.DM(quat_of_matrix(d["tool"]["rotation"]))

    def frames(self, th):
        """Frames {0..n} in the base frame: rotations, origins, and the end-effector pose."""
        R, p, q = self.mount_R, self.mount_p, self.mount_q
        Rs, ps = [R], [p]
        for k in range(self.n):
            t = th[k] + self.offset[k]
            ct, st, cal, sal = ca.cos(t), ca.sin(t), math.cos(self.alpha[k]), math.sin(self.alpha[k])
            p = p + R @ ca.vertcat(self.a[k] * ct, self.a[k] * st, self.d[k])
            R = R @ ca.vertcat(ca.horzcat(ct, -st * cal, st * sal),
                               ca.horzcat(st, ct * cal, -ct * sal), ca.horzcat(0, sal, cal))
            q = qmul(qmul(q, ca.vertcat(ca.cos(t / 2), 0, 0, ca.sin(t / 2))),
                     ca.DM([math.cos(self.alpha[k] / 2), math.sin(self.alpha[k] / 2), 0, 0]))
            Rs.append(R)
            ps.append(p)
        return Rs, ps, p + R @ self.tool_p, qmul(q, self.tool_q)

    def mass_moment(self, th):
        """c = Σ m_k ρ_k (link CoMs from the base CoM, base frame)."""
        Rs, ps, _, _ = self.frames(th)
        return sum(self.m[k] * (ps[k + 1] + Rs[k + 1] @ self.com[k]) for k in range(self.n))

    def omega(self, th, dth):
        """Base angular velocity (base frame) of zero momentum, per unit of dth's time."""
        Rs, ps, _, _ = self.frames(th)
        n = self.n
        rho = [ps[k + 1] + Rs[k + 1] @ self.com[k] for k in range(n)]
        Ib = [Rs[k + 1] @ self.inertia[k] @ Rs[k + 1].T for k in range(n)]
        c = sum(self.m[k] * rho[k] for k in range(n))
        A = self.I0 + skew(c) @ skew(c) / self.M
        for k in range(n):
            A = A + Ib[k] - self.m[k] * skew(rho[k]) @ skew(rho[k])
        drho = [None] * n  # ρ̇_k from the joints: = Σ_{j<=k} θ̇_j z_{j-1} × (ρ_k − o_{j-1})
        for k in range(n):
            drho[k] = sum(dth[j] * ca.cross(Rs[j][:, 2], rho[k] - ps[j]) for j in range(k + 1))
        lin = sum(self.m[k] * drho[k] for k in range(n))
        ang = ca.DM.zeros(3)
        wk = ca.DM.zeros(3)
        for k in range(n):
            wk = wk + Rs[k][:, 2] * dth[k]  # ω_k − ω0
            ang = ang + self.m[k] * ca.cross(rho[k], drho[k]) + Ib[k] @ wk
        rhs = ang - ca.cross(c, lin) / self.M
        return -ca.solve(A, rhs)


# ---------------------------------------------------------------- the problem in CasADi
def magnus_step(arm: Arm, h: float):
    """One 6th-order Magnus step of length h in τ on 3 Gauss nodes (Blanes, Casas & Ros), for the
    right multiplication dQ/dτ = Q ⊗ A, A = (0, ω/2): the left-form formula with every
    commutator negated; [a, b] of pure quaternions is 2 a × b. Inputs Q, then (θ, θ') at the
    three nodes."""
    n = arm.n
    Q = ca.SX.sym("Q", 4)
    tq = [ca.SX.sym(f"t{j}", n) for j in range(3)]
    dq = [ca.SX.sym(f"d{j}", n) for j in range(3)]
    a = [arm.omega(tq[j], dq[j]) / 2 for j in range(3)]
    br = lambda u, v: -2 * ca.cross(u, v)
    b1, b2, b3 = h * a[1], math.sqrt(15) * h / 3 * (a[2] - a[0]), 10 * h / 3 * (a[2] - 2 * a[1] + a[0])
    c1 = br(b1, b2)
    c2 = -br(b1, 2 * b3 + c1) / 60
    v = b1 + b3 / 12 + br(-20 * b1 - b3 + c1, b2 + c2) / 240
    ins = [Q] + [z for j in range(3) for z in (tq[j], dq[j])]
    return ca.Function("step", ins, [qmul(Q, qexp(v))])


GAUSS = 0.5 - math.sqrt(15) / 10  # the first of the 3 Gauss–Legendre nodes on [0, 1]


def gauss_nodes(steps: int) -> np.ndarray:
    """The 3 Gauss nodes of each of ``steps`` uniform steps of [0, 1], in order."""
    h = 1.0 / steps
    return np.array([[(k + GAUSS) * h, (k + 0.5) * h, (k + 1 - GAUSS) * h] for k in range(steps)]).ravel()


def blend(taus):
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives."""
    t = np.asarray(taus, dtype=float)
    return (10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5, 30 * t ** 2 - 60 * t ** 3 + 30 * t ** 4,
            60 * t - 180 * t ** 2 + 120 * t ** 3)


def monomial_basis(K: int):
    """The joint family's shape terms b_k = 64 τ³(1−τ)³(2τ−1)^(k−1), k = 1..K: a function of
    numeric τ giving (B, B', B''), each (len τ) × K."""
    P = np.polynomial.Polynomial
    polys = [64 * P([0, 0, 0, 1]) * P([1, -1]) ** 3 * P([-1, 2]) ** k for k in range(K)]

    def basis(taus):
        t = np.asarray(taus, dtype=float)
        return tuple(np.column_stack([p.deriv(o)(t) if o else p(t) for p in polys]) for o in range(3))
    return basis


def spline_basis(M: int):
    """fbswarm's spline shape terms (src/trajectory/spline.rs): the quintic B-splines on the
    clamped knots 0 (×6), 1/M, …, (M−1)/M, 1 (×6), less the three at each end, so M − 1 per
    joint; (B, B', B'') at numeric τ by the Cox–de Boor recurrence and its derivative rule."""
    p = 5
    knots = np.clip(np.arange(M + 2 * p + 1) - p, 0, M) / M

    def basis(taus):
        t = np.asarray(taus, dtype=float)
        # degree 0: the span t_i <= τ < t_{i+1}; τ = 1 takes the last nonempty span
        tab = [np.array([(knots[i] <= t) & (t < knots[i + 1]) for i in range(len(knots) - 1)], dtype=float)]
        tab[0][p + M - 1, t >= 1] = 1.0
        gap = lambda i, d: knots[i + d] - knots[i]
        div = lambda x, g: x / g if g > 0 else 0.0 * x
        for d in range(1, p + 1):  # values of degree d, rows i = 0..len(knots) − 2 − d
            prev = tab[-1]
            tab.append(np.array([div((t - knots[i]) * prev[i], gap(i, d))
                                 + div((knots[i + d + 1] - t) * prev[i + 1], gap(i + 1, d))
                                 for i in range(len(knots) - 1 - d)]))
        out = [tab[p]]
        low = tab  # derivatives of order o − 1 by degree, lifted one order per pass
        for o in (1, 2):
            nxt = [None] * (p + 1)
            for d in range(o, p + 1):
                nxt[d] = np.array([d * (div(low[d - 1][i], gap(i, d)) - div(low[d - 1][i + 1], gap(i + 1, d)))
                                   for i in range(len(knots) - 1 - d)])
            out.append(nxt[p])
            low = nxt
        return tuple(b[3:3 + M - 1].T for b in out)
    return basis


class CasadiProblem:
    def __init__(self, arm: Arm, theta0, target, K: int, steps: int, grid: int, tf: float = TF,
                 margin: float = 0.0, basis=None):
        """The family with free final angles; ``basis`` (default: the K monomial terms) gives the
        shape terms' values and τ-derivatives at numeric τ (see ``monomial_basis``)."""
        basis = basis or monomial_basis(K)
        K = basis(np.array([0.5]))[0].shape[1]
        self.arm, self.K, self.N, self.tf = arm, K, steps, tf
        n = arm.n
        self.dim = n + n * K
        a1, a2 = (arm.hi - arm.lo) / 2, (arm.hi + arm.lo) / 2
        x = ca.SX.sym("x", self.dim)
        u0 = np.arcsin((np.asarray(theta0) - a2) / a1)
        uf = ca.asin((x[:n] - a2) / a1)
        C = ca.reshape(x[n:], K, n).T  # row i: joint i's K coefficients

        def at(taus):
            """(θ, θ', θ'') at numeric τ, each n × len(τ), as SX of x (τ-derivatives)."""
            L = len(taus)
            s = blend(taus)
            B = basis(taus)
            rep = lambda v: ca.repmat(v, 1, L)
            d = rep(uf - u0)
            u, du, ddu = (d * ca.repmat(ca.DM(s[o]).T, n, 1) + C @ ca.DM(B[o]).T for o in range(3))
            u = u + rep(ca.DM(u0))
            A1, A2 = ca.repmat(ca.DM(a1), 1, L), ca.repmat(ca.DM(a2), 1, L)
            return (A1 * ca.sin(u) + A2, A1 * ca.cos(u) * du, A1 * (ca.cos(u) * ddu - ca.sin(u) * du ** 2))
        self.at = lambda taus: ca.Function("at", [x], list(at(np.asarray(taus, dtype=float))))

        self.step = magnus_step(arm, 1.0 / steps)
        thq = ca.SX.sym("th", n)
        _, _, pe, qe = arm.frames(thq)
        self.pose = ca.Function("pose", [thq], [pe, qe, arm.mass_moment(thq)])
        self.c0 = np.array(self.pose(ca.DM(theta0))[2]).ravel()
        self.target_p, self.target_q = (np.asarray(v_, dtype=float) for v_ in target)

        # The trajectory at the Gauss nodes and on the rate grid: one SX function of x (sparse,
        # cheap derivatives); the attitude chain on top of it is an MX graph of step calls.
        th_n, dth_n, _ = at(gauss_nodes(steps))
        _, d1, d2 = at(np.arange(1, grid + 1) / (grid + 1))
        rates = ca.vertcat(ca.vec(d1) / tf, ca.vec(d2) / tf ** 2)
        self.samples = ca.Function("samples", [x], [th_n, dth_n, rates])
        self.rate_lim = (1 - margin) * np.concatenate([np.tile(arm.vmax, grid), np.tile(arm.amax, grid)])
        X = ca.MX.sym("x", self.dim)
        th_n, dth_n, self.rates = self.samples(X)
        Qk, Qs = ca.DM([1, 0, 0, 0]), []
        for k in range(steps):
            Qk = self.step(Qk, *[z for j in range(3 * k, 3 * k + 3) for z in (th_n[:, j], dth_n[:, j])])
            Qs.append(Qk)
        Qf = Qk
        pe_f, qe_f, c_f = self.pose(X[:n])
        base_p = self.c0 / arm.M - qrot(Qf) @ c_f / arm.M
        ee_p = base_p + qrot(Qf) @ pe_f
        ee_q = qmul(Qf, qe_f)
        self.X, self.Qs, self.Qf = X, ca.horzcat(*Qs), Qf
        self.pose_err = ca.vertcat(ee_p - self.target_p, qmul(qconj(ca.DM(self.target_q)), ee_q)[1:4])
        self.outputs = ca.Function("outputs", [X], [Qf, base_p, ee_p, ee_q, self.Qs])

    def solver(self, objective: str, lo, hi, opts: dict):
        """(nlpsol, lbx, ubx, lbg, ubg) of the ``final`` or ``peak`` problem."""
        vq = self.Qf[1:4]
        g = [self.pose_err, self.rates]
        lbg = [np.zeros(6), -self.rate_lim]
        ubg = [np.zeros(6), self.rate_lim]
        if objective == "final":
            w, f = self.X, 0.5 * ca.dot(vq, vq)
            lbx, ubx = np.asarray(lo), np.asarray(hi)
        else:
            # Epigraph in y = sin²(z/2), monotone in z on [0, π]: ‖vec Q_k‖² <= y at every node;
            # the final rotation as a box on the components of vec Q(t_f), |v_i| <= sin(φmax/2)/√3
            # (inside the ball ‖v‖ <= sin(φmax/2); a squared-norm form has a vanishing gradient).
            y = ca.MX.sym("y")
            w, f = ca.vertcat(self.X, y), y
            sf = math.sin(math.radians(FINAL_ROTATION_DEG) / 2) / math.sqrt(3)
            # (In units of the limit: IPOPT relaxes bounds by 1e-8 · max(1, |bound|).)
            g += [ca.sum1(self.Qs[1:4, :] ** 2).T - y, vq / sf]
            lbg += [np.full(self.N, -np.inf), -np.ones(3)]
            ubg += [np.zeros(self.N), np.ones(3)]
            lbx, ubx = np.append(lo, 0.0), np.append(hi, 1.0)
        nlp = {"x": w, "f": f, "g": ca.vertcat(*g)}
        return (ca.nlpsol("ipopt_" + objective, "ipopt", nlp, opts), lbx, ubx,
                np.concatenate(lbg), np.concatenate(ubg))


# ---------------------------------------------------------------- the free path
_P = np.polynomial.Polynomial
# Quintic Hermite basis on s ∈ [0, 1], in the order of the data (p0, p0', p0'', p1, p1', p1'').
HERMITE = [_P([1, 0, 0, -10, 15, -6]), _P([0, 1, 0, -6, 8, -3]), _P([0, 0, 0.5, -1.5, 1.5, -0.5]),
           _P([0, 0, 0, 10, -15, 6]), _P([0, 0, 0, -4, 7, -3]), _P([0, 0, 0, 0.5, -1, 0.5])]


def bernstein_weights(order):
    """(6 × d+1): the Bernstein coefficients (degree d = 5 − order, on s ∈ [0, 1]) of the
    order-th s-derivative of each Hermite basis function: the curve lies in their hull."""
    d = 5 - order
    out = np.zeros((6, d + 1))
    for m, hb in enumerate(HERMITE):
        a = np.zeros(d + 1)
        c = (hb.deriv(order) if order else hb).coef
        a[:len(c)] = c
        out[m] = [sum(math.comb(k, i) / math.comb(d, i) * a[i] for i in range(k + 1)) for k in range(d + 1)]
    return out


def hermite_weights(s, order):
    """(6 × len s): the order-th s-derivative of each Hermite basis function at s."""
    s = np.asarray(s, dtype=float)
    return np.array([hb.deriv(order)(s) if order else hb(s) for hb in HERMITE])


class FreePath:
    """The cartesian task over free joint paths: θ(τ) piecewise quintic Hermite on N uniform
    segments of τ, attitude by multiple shooting.

    Decision w = (θf, knots, Q, [y]): θf the free final angles (n); at each interior knot
    j = 1..N−1 the values θ_j, v_j, a_j (θ'_j = θ̇max·t_f·v_j, θ''_j = θ̈max·t_f²·a_j, so both are
    O(1) and the knots' rate limits are the bounds |v|, |a| <= 1); Q_1..Q_N the base
    quaternion at each segment end (Q_0 = identity); y the peak epigraph variable. Segment j
    carries z_j = (θ, hθ', h²θ'') at both its knots (h = 1/N) and θ(τ_j + h s) =
    Σ_m H_m(s) z_j,m, continuous with θ', θ'' across the knots; θ0, θ'(0) = θ''(0) = 0 and
    θ(1) = θf, θ'(1) = θ''(1) = 0 are fixed. ``per_seg`` Magnus-6 steps per segment from
    Q_{j−1} give the segment's step-end quaternions; the last must equal Q_j."""

    def __init__(self, arm: Arm, theta0, target, segments: int, per_seg: int, grid: int,
                 tf: float = TF, margin: float = 0.0, rates: str = "sampled"):
        self.arm, self.N, self.per_seg, self.tf = arm, segments, per_seg, tf
        n, N = arm.n, segments
        self.theta0 = np.asarray(theta0, dtype=float)
        self.h = h = 1.0 / N
        self.d1s, self.d2s = arm.vmax * tf, arm.amax * tf ** 2  # knot scales of θ' and θ''
        self.nk = 3 * n * (N - 1)
        self.dim = n + self.nk + 4 * N

        # One segment: (Q_a, z) -> step-end quaternions (4 × per_seg); z = 6n data, n × 6 as Z.
        z = ca.SX.sym("z", 6 * n)
        Z = ca.reshape(z, n, 6)
        step = magnus_step(arm, h / per_seg)
        sn = gauss_nodes(per_seg)
        th, dth = Z @ ca.DM(hermite_weights(sn, 0)), Z @ ca.DM(hermite_weights(sn, 1)) / h
        Qa = ca.SX.sym("Qa", 4)
        Qk, ends = Qa, []
        for k in range(per_seg):
            Qk = step(Qk, *[v for j in range(3 * k, 3 * k + 3) for v in (th[:, j], dth[:, j])])
            ends.append(Qk)
        self.segment = ca.Function("segment", [Qa, z], [ca.horzcat(*ends)])
        # Joint limits and rates inside a segment (the knots are bounds on w): on r samples
        # (``rates="sampled"``), or on the Bernstein coefficients of θ, θ', θ'' per segment
        # (``"hull"``: sufficient, so the limits then hold everywhere, at some cost in freedom).
        if rates == "hull":
            wts = [bernstein_weights(o) for o in range(3)]
        else:
            r = max(2, -(-grid // N))
            wts = [hermite_weights(np.arange(1, r + 1) / (r + 1), o) for o in range(3)]
        cnt = [w_.shape[1] for w_ in wts]
        self.inner = ca.Function("inner", [z], [ca.vertcat(
            ca.vec(Z @ ca.DM(wts[0])),
            ca.vec(Z @ ca.DM(wts[1])) / (h * tf),
            ca.vec(Z @ ca.DM(wts[2])) / (h * h * tf * tf))])
        lim = 1 - margin
        self.inner_lo = np.tile(np.concatenate([np.tile(arm.lo, cnt[0]), -lim * np.tile(arm.vmax, cnt[1]),
                                                -lim * np.tile(arm.amax, cnt[2])]), N)
        self.inner_hi = np.tile(np.concatenate([np.tile(arm.hi, cnt[0]), lim * np.tile(arm.vmax, cnt[1]),
                                                lim * np.tile(arm.amax, cnt[2])]), N)
        self.lim = lim

        thq = ca.SX.sym("th", n)
        _, _, pe, qe = arm.frames(thq)
        self.pose = ca.Function("pose", [thq], [pe, qe, arm.mass_moment(thq)])
        self.c0 = np.array(self.pose(ca.DM(theta0))[2]).ravel()
        self.target_p, self.target_q = (np.asarray(v_, dtype=float) for v_ in target)

        W = ca.MX.sym("w", self.dim)
        thf = W[:n]
        kn = ca.reshape(W[n:n + self.nk], 3 * n, N - 1)
        Qv = ca.reshape(W[n + self.nk:], 4, N)
        D = self.data(thf, kn)
        za = ca.vertcat(D[:, :N], D[:, 1:])  # segment j: its left then its right knot
        Qa = ca.horzcat(ca.DM([1, 0, 0, 0]), Qv[:, :N - 1])
        ends = self.segment.map(N)(Qa, za)  # 4 × (N·per_seg)
        self.W, self.Qs, Qf = W, ends, Qv[:, N - 1]
        self.cont = ca.vec(ends[:, per_seg - 1::per_seg] - Qv)
        self.inner_g = ca.vec(self.inner.map(N)(za))
        pe_f, qe_f, c_f = self.pose(thf)
        base_p = self.c0 / arm.M - qrot(Qf) @ c_f / arm.M
        ee_p, ee_q = base_p + qrot(Qf) @ pe_f, qmul(Qf, qe_f)
        self.Qf = Qf
        self.pose_err = ca.vertcat(ee_p - self.target_p, qmul(qconj(ca.DM(self.target_q)), ee_q)[1:4])
        self.ends = ca.Function("ends", [W], [ends])

    def data(self, thf, kn):
        """The knot data (θ; hθ'; h²θ''), 3n × (N + 1), from θf and the interior knots."""
        n, h = self.arm.n, self.h
        rest = lambda th: ca.vertcat(th, ca.DM.zeros(2 * n))
        scale = ca.DM(np.concatenate([np.ones(n), h * self.d1s, h * h * self.d2s]))
        inner = kn * ca.repmat(scale, 1, self.N - 1)
        return ca.horzcat(rest(ca.DM(self.theta0)), inner, rest(thf))

    def bounds(self):
        n, arm, N = self.arm.n, self.arm, self.N
        k_lo = np.tile(np.concatenate([arm.lo, -self.lim * np.ones(2 * n)]), N - 1)
        k_hi = np.tile(np.concatenate([arm.hi, self.lim * np.ones(2 * n)]), N - 1)
        q = np.full(4 * N, 1.5)
        return np.concatenate([arm.lo, k_lo, -q]), np.concatenate([arm.hi, k_hi, q])

    def solver(self, objective: str, opts: dict):
        """(nlpsol, lbx, ubx, lbg, ubg) of the ``final`` or ``peak`` problem."""
        vq = self.Qf[1:4]
        g = [self.pose_err, self.cont, self.inner_g]
        lbg = [np.zeros(6), np.zeros(4 * self.N), self.inner_lo]
        ubg = [np.zeros(6), np.zeros(4 * self.N), self.inner_hi]
        lbx, ubx = self.bounds()
        if objective == "final":
            w, f = self.W, 0.5 * ca.dot(vq, vq)
        else:  # as CasadiProblem.solver: y = sin²(z/2) over every step end, the final as a box
            y = ca.MX.sym("y")
            w, f = ca.vertcat(self.W, y), y
            sf = math.sin(math.radians(FINAL_ROTATION_DEG) / 2) / math.sqrt(3)
            m = self.Qs.shape[1]
            g += [ca.sum1(self.Qs[1:4, :] ** 2).T - y, vq / sf]
            lbg += [np.full(m, -np.inf), -np.ones(3)]
            ubg += [np.zeros(m), np.ones(3)]
            lbx, ubx = np.append(lbx, 0.0), np.append(ubx, 1.0)
        nlp = {"x": w, "f": f, "g": ca.vertcat(*g)}
        return (ca.nlpsol("free_" + objective, "ipopt", nlp, opts), lbx, ubx,
                np.concatenate(lbg), np.concatenate(ubg))

    # ---- numeric side
    def start(self, thetaf, coeffs=None, path=None):
        """w of the path θ0 + (θf − θ0) s(τ) + Σ_k c_ik b_k(τ) (the straight path for c = 0, a
        quintic, so exact in this family), or of ``path`` (τ ↦ θ, θ', θ'', each n × len τ)
        interpolated at the knots; the knots clipped into the bounds, and Q by a forward sweep
        of the segments (continuity holds at the start)."""
        thetaf = np.asarray(thetaf, dtype=float)
        t = np.arange(1, self.N) / self.N
        if path is None:
            s = blend(t)
            vals = [self.theta0[:, None] * (o == 0) + (thetaf - self.theta0)[:, None] * s[o][None, :]
                    for o in range(3)]
            if coeffs is not None:
                B = monomial_basis(coeffs.shape[1])(t)
                vals = [v + coeffs @ B[o].T for o, v in enumerate(vals)]
        else:
            vals = path(t)
        kn = np.vstack([np.clip(vals[0], self.arm.lo[:, None], self.arm.hi[:, None]),
                        np.clip(vals[1] / self.d1s[:, None], -self.lim, self.lim),
                        np.clip(vals[2] / self.d2s[:, None], -self.lim, self.lim)])
        return self.sweep(thetaf, kn)

    def sweep(self, thetaf, kn):
        """w with the Q_j of a forward sweep of the segments for θf and the knots (3n × N−1)."""
        D = np.array(self.data(ca.DM(thetaf), ca.DM(kn)))
        Q, Qs = np.array([1.0, 0, 0, 0]), []
        for j in range(self.N):
            Q = np.array(self.segment(Q, np.concatenate([D[:, j], D[:, j + 1]])))[:, -1]
            Qs.append(Q)
        return np.concatenate([thetaf, kn.T.ravel(), np.concatenate(Qs)])

    def unpack(self, w):
        n = self.arm.n
        thf = np.asarray(w[:n])
        kn = np.asarray(w[n:n + self.nk]).reshape(self.N - 1, 3 * n).T
        return thf, kn, np.array(self.data(ca.DM(thf), ca.DM(kn)))

    def curve(self, D, taus, order):
        """θ^(order)(τ) (τ-derivatives) of the knot data D at numeric τ, n × len τ (numpy)."""
        taus = np.asarray(taus, dtype=float)
        j = np.minimum((taus * self.N).astype(int), self.N - 1)
        s = taus * self.N - j
        Wt = hermite_weights(s, order)  # 6 × L
        n = self.arm.n
        out = np.zeros((n, len(taus)))
        for m in range(6):
            col = j + (1 if m >= 3 else 0)
            out += D[(m % 3) * n:(m % 3 + 1) * n, col] * Wt[m]
        return out / self.h ** order


def magnus6_numpy(omega, h, q, taus3):
    """One numpy Magnus-6 step (same formula as ``magnus_step``) with ω(τ) given at 3 nodes."""
    a = [omega(t) / 2 for t in taus3]
    br = lambda u, v: -2 * np.cross(u, v)
    b1, b2, b3 = h * a[1], math.sqrt(15) * h / 3 * (a[2] - a[0]), 10 * h / 3 * (a[2] - 2 * a[1] + a[0])
    c1 = br(b1, b2)
    c2 = -br(b1, 2 * b3 + c1) / 60
    v = b1 + b3 / 12 + br(-20 * b1 - b3 + c1, b2 + c2) / 240
    ang = np.linalg.norm(v)
    e = np.concatenate([[math.cos(ang)], (math.sin(ang) / ang if ang > 0 else 1.0) * v])
    pw, pv, qw, qv = q[0], q[1:], e[0], e[1:]
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def dense_free_check(fp: FreePath, w, prob, per_seg: int = 40):
    """The free path's numbers by fbswarm's physics, independently of the NLP: a numpy Magnus-6
    rollout with ``per_seg`` steps per segment (steps aligned with the knots, where θ''' jumps)
    on fbswarm's momentum map (``fb.base_twist``, base frame), the end-effector pose by
    ``fb.kinematics`` with the base placed by the fixed system CoM, and the limits on a dense
    sample of the curve."""
    robot = prob.robot
    thf, _, D = fp.unpack(w)
    omega = lambda t: np.asarray(fb.base_twist(robot, fp.curve(D, [t], 0)[:, 0], fp.curve(D, [t], 1)[:, 0]))[3:]
    steps = fp.N * per_seg
    h = 1.0 / steps
    q, qs = np.array([1.0, 0, 0, 0]), []
    for k in range(steps):
        q = magnus6_numpy(omega, h, q, [(k + GAUSS) * h, (k + 0.5) * h, (k + 1 - GAUSS) * h])
        qs.append(q)
    qs = np.array(qs)
    g0 = np.asarray(fb.kinematics(robot, fp.theta0).system_com)
    g1 = np.asarray(fb.kinematics(robot, thf, base_quat=q).system_com)
    kin = fb.kinematics(robot, thf, base_quat=q, base_pos=g0 - g1)
    tp, tq = (np.asarray(v, dtype=float) for v in prob.target)
    eq = np.asarray(kin.ee_quat)
    tc = np.concatenate([[tq[0]], -tq[1:]])
    dq = np.concatenate([[tc[0] * eq[0] - tc[1:] @ eq[1:]], tc[0] * eq[1:] + eq[0] * tc[1:] + np.cross(tc[1:], eq[1:])])
    taus = np.linspace(0, 1, 100 * fp.N + 1)
    th, d1, d2 = (fp.curve(D, taus, o) for o in range(3))
    arm = fp.arm
    exc = max((np.abs(d1).max(axis=1) / (arm.vmax * fp.tf)).max(), (np.abs(d2).max(axis=1) / (arm.amax * fp.tf ** 2)).max()) - 1
    lim = max((th - arm.hi[:, None]).max(), (arm.lo[:, None] - th).max())
    return {"peak_deg": math.degrees(float(rot_angle(qs).max())), "final_deg": math.degrees(float(rot_angle(q)[0])),
            "ee_m": float(np.linalg.norm(np.asarray(kin.ee_pos) - tp)),
            "ee_rad": float(2 * math.asin(min(1.0, np.linalg.norm(dq[1:])))),
            "rate_exc": float(max(exc, 0.0)), "limit_exc_rad": float(max(lim, 0.0)), "dense_steps": steps}


# ---------------------------------------------------------------- evaluation by fbswarm
def make_problem(theta0, thetaf, K, objective="final", segments=None, clearance=None):
    """fbswarm's cartesian problem: the joint family with K terms, or with ``segments`` the
    spline family of M = segments; ``clearance`` None is fbswarm's default (0.05 m)."""
    kw = dict(problem="cartesian", theta0=list(theta0), thetaf=list(thetaf), shape_terms=K, tf=TF)
    if segments is not None:
        kw.update(family="spline", segments=segments, shape_terms=None)
    if objective == "peak":
        kw.update(objective="peak", final_rotation=FINAL_ROTATION_DEG)
    if clearance is not None:
        kw.update(clearance=clearance)
    return fb.PlanningProblem(**kw)


def judge(prob, x, peak_steps):
    """A plan's numbers as fbswarm sees them (fbswarm's physics and exact rate peaks)."""
    f = prob.feasibility(x)
    roll = fb.rollout(prob.robot, prob.trajectory(x), steps=peak_steps)
    return {"final_deg": math.degrees(prob.terms(x)["attitude_change_rad"]),
            "peak_deg": math.degrees(float(rot_angle(roll.base_quat).max())),
            "ee_m": float(f["ee_position_m"]), "ee_rad": float(f["ee_attitude_rad"]),
            "rate_exc": max(float(f["velocity"]), float(f["acceleration"])),
            "feas": bool(f["feasible"])}


def row(scen, obj, solver, x, prob, peak_steps, secs, extra=None):
    r = {"scenario": scen, "objective": obj, "solver": solver, "time_s": secs}
    r.update(judge(prob, x, peak_steps))
    r["obj_deg"] = r["final_deg"] if obj == "final" else r["peak_deg"]
    r["x"] = [float(v) for v in x]
    r.update(extra or {})
    return r


# ---------------------------------------------------------------- runs
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def box(prob, args):
    """IPOPT's bounds on x: the local stage's box (``--box local``) or the swarm's."""
    if getattr(args, "box", "local") == "swarm":
        return prob.bounds
    lo, hi = prob.core.nlp_bounds
    return np.asarray(lo[:prob.core.dim]), np.asarray(hi[:prob.core.dim])


def run_ipopt(cp, prob, objective, starts, args):
    """One IPOPT solve per start; the NLP (and its derivatives) is built once, timed apart."""
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": args.max_iter,
                                           "tol": args.tol, "sb": "yes"}}
    if args.hessian == "lbfgs":
        opts["ipopt"]["hessian_approximation"] = "limited-memory"
    t0 = time.perf_counter()
    solver, lbx, ubx, lbg, ubg = cp.solver(objective, *box(prob, args), opts)
    setup = time.perf_counter() - t0
    results = []
    for i, x0 in enumerate(starts):
        x0 = np.asarray(x0, dtype=float)
        if objective == "peak":  # y starts just above the start's own largest ‖vec Q_k‖²
            qs = np.array(cp.outputs(x0)[4]).T
            x0 = np.append(x0, min(1.0, np.sum(qs[:, 1:] ** 2, axis=1).max() + 1e-4))
        t0 = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        secs = time.perf_counter() - t0
        st = solver.stats()
        w = np.array(sol["x"]).ravel()
        node_peak = (2 * math.asin(math.sqrt(max(0.0, min(1.0, w[-1])))) if objective == "peak"
                     else float(rot_angle(np.array(cp.outputs(w)[4]).T).max()))
        results.append({"start": i, "x": w[:cp.dim], "secs": secs, "status": st["return_status"],
                        "iter": int(st["iter_count"]), "node_peak_deg": math.degrees(node_peak),
                        "hess_share": st["t_wall_nlp_hess_l"] / secs if "t_wall_nlp_hess_l" in st else 0.0})
    return results, setup


def scenario(name, objective, args, arm, report, path="family", size=None):
    """IPOPT over the joint family (K = ``size``, default the scenario's) or over fbswarm's
    spline family (M = ``size``), from fbswarm's multistart points, beside fbswarm's plans;
    every plan judged by fbswarm. Returns the rows it added to ``report``."""
    th0, thf, K = SCENARIOS[name]
    M = None
    if path == "spline":
        M = size or 8
        K, label = M - 1, f"M={M}"
    else:
        K = size or args.K or K
        label = f"K={K}"
    fb_side = True
    try:
        prob = make_problem(th0, thf, K, objective, M, args.clearance)
    except TypeError:
        if objective != "peak":
            raise
        print(f"[{name}/{objective}] fbswarm peak objective not available")
        prob, fb_side = make_problem(th0, thf, K, segments=M, clearance=args.clearance), False
    t0 = time.perf_counter()
    cp = CasadiProblem(arm, th0, prob.target, K, args.steps, args.grid, margin=args.margin,
                       basis=spline_basis(M) if M else None)
    built = time.perf_counter() - t0
    starts = prob.core.multistart_starts(args.starts, args.seed)
    res, setup = run_ipopt(cp, prob, objective, starts, args)
    rows = []
    for r in res:
        rw = row(name, objective, f"ipopt#{r['start']}", r["x"], prob, args.peak_steps, r["secs"],
                 {k: r[k] for k in ("status", "iter", "node_peak_deg", "hess_share")} | {"K": K, "path": label})
        rows.append(rw)
        print(f"  [{name}/{objective} {label}] start {r['start']}: {r['status']}, {r['iter']} it, "
              f"{r['secs']:.2f} s ({100 * r['hess_share']:.0f}% in the Hessian), objective "
              f"{rw['obj_deg']:.4g} deg (final {rw['final_deg']:.3g}, "
              f"peak {rw['peak_deg']:.4g}), exact rate excess {rw['rate_exc']:.1e}, ee {rw['ee_m']:.1e} m",
              flush=True)
    total = sum(r["secs"] for r in res)
    # IPOPT's own pick: a solve it reports as solved, then the least objective.
    best = dict(min(rows, key=lambda r: (r["status"] not in SOLVED, r["obj_deg"])),
                solver=f"ipopt best/{len(res)}", time_s=total, setup_s=built + setup)
    print(f"  [{name}/{objective} {label}] IPOPT: {total:.1f} s over {len(res)} starts "
          f"(+ {built + setup:.1f} s to build the NLP and its derivatives)", flush=True)
    out = [best] + (rows if args.per_start else [])
    if fb_side:
        methods = [("fbswarm local", {"method": "local"})] + ([] if args.quick else [("fbswarm hybrid", {})])
        for who, kw in methods:
            t0 = time.perf_counter()
            pr = fb.plan(prob, seed=args.seed, starts=args.starts, **kw)
            rw = row(name, objective, who, pr.x, prob, args.peak_steps, float(pr.result.elapsed),
                     {"wall_s": time.perf_counter() - t0, "K": K, "path": label})
            if hasattr(pr, "peak_rotation"):
                rw["fb_recorded_peak_deg"] = math.degrees(pr.peak_rotation)
            rw["ratio"] = total / rw["time_s"]
            out.append(rw)
    report.extend(out)
    return out


def free_scenario(name, objective, args, arm, report):
    """IPOPT over free paths (``FreePath``, N = ``args.segments``) from the straight path and
    ``args.free_starts`` − 1 perturbed ones; each result checked by ``dense_free_check``."""
    th0, thf, _ = SCENARIOS[name]
    N = args.segments or 30
    label = f"free N={N}" + ("h" if args.free_rates == "hull" else "")
    prob = make_problem(th0, thf, 2, objective, clearance=args.clearance)  # the target and robot
    t0 = time.perf_counter()
    fp = FreePath(arm, th0, prob.target, N, args.per_segment, args.grid, margin=args.margin,
                  rates=args.free_rates)
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": args.max_iter,
                                           "tol": args.tol, "sb": "yes"}}
    if args.hessian == "lbfgs":
        opts["ipopt"]["hessian_approximation"] = "limited-memory"
    solver, lbx, ubx, lbg, ubg = fp.solver(objective, opts)
    built = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed)
    starts = [fp.start(thf)] + [fp.start(thf, rng.normal(0.0, args.perturb, (arm.n, 2)))
                                for _ in range(args.free_starts - 1)]
    rows = []
    for i, w0 in enumerate(starts):
        if objective == "peak":
            q = np.array(fp.ends(w0))
            w0 = np.append(w0, min(1.0, np.sum(q[1:] ** 2, axis=0).max() + 1e-4))
        t0 = time.perf_counter()
        sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        secs = time.perf_counter() - t0
        st = solver.stats()
        w = np.array(sol["x"]).ravel()
        q = np.array(fp.ends(w[:fp.dim])).T
        node_peak = math.degrees(float(rot_angle(q).max()))
        node_final = math.degrees(float(rot_angle(q[-1])[0]))
        g = np.array(sol["g"]).ravel()
        viol = float(max(np.max(lbg - g), np.max(g - ubg), 0.0))
        d = dense_free_check(fp, w[:fp.dim], prob, args.dense_per_segment)
        # fbswarm's tolerances (rates 1e-9 relative, pose 1e-6, final limit + 1e-9 rad); joint
        # limits 1e-7 rad (IPOPT relaxes bounds by 1e-8·|bound|; fbswarm's families hold them exactly).
        tol = FINAL_ROTATION_DEG + math.degrees(1e-9) if objective == "peak" else math.inf
        feas = (d["ee_m"] <= 1e-6 and d["ee_rad"] <= 1e-6 and d["rate_exc"] <= 1e-9
                and d["limit_exc_rad"] <= 1e-7 and d["final_deg"] <= tol)
        rw = {"scenario": name, "objective": objective, "solver": f"ipopt#{i}", "path": label, "K": "",
              "time_s": secs, "status": st["return_status"], "iter": int(st["iter_count"]),
              "node_peak_deg": node_peak, "node_final_deg": node_final, "nlp_viol": viol, **d,
              "feas": feas, "feas_by": "dense check", "w": [float(v) for v in w]}
        rw["obj_deg"] = rw["final_deg"] if objective == "final" else rw["peak_deg"]
        rows.append(rw)
        print(f"  [{name}/{objective} {label}] start {i}: {rw['status']}, {rw['iter']} it, {secs:.2f} s; "
              f"nodes: peak {node_peak:.4g} deg, final {node_final:.3g} deg, NLP violation {viol:.1e}; "
              f"dense ({d['dense_steps']} steps, fbswarm's momentum map): peak {d['peak_deg']:.4g} deg, "
              f"final {d['final_deg']:.5e} deg, ee {d['ee_m']:.1e} m / {d['ee_rad']:.1e} rad, "
              f"rate excess {d['rate_exc']:.1e}, limit excess {d['limit_exc_rad']:.1e} rad", flush=True)
    total = sum(r["time_s"] for r in rows)
    node_obj = lambda r: r["node_final_deg"] if objective == "final" else r["node_peak_deg"]
    best = dict(min(rows, key=lambda r: (r["status"] not in SOLVED, node_obj(r))),
                solver=f"ipopt best/{len(rows)}", time_s=total, setup_s=built)
    print(f"  [{name}/{objective} {label}] IPOPT: {total:.1f} s over {len(rows)} starts "
          f"(+ {built:.1f} s to build the NLP and its derivatives; {fp.dim + (objective == 'peak')} "
          f"variables, {N * args.per_segment} Magnus steps)", flush=True)
    out = [best] + (rows if args.per_start else [])
    report.extend(out)
    return out


def side_by_side(args, arm, report):
    """The default task, peak objective, no clearance: IPOPT free path, IPOPT spline M = 8 and
    16, IPOPT family K = 4, and fbswarm's ``fb.plan`` on the same spline and family problems."""
    args.clearance = 0.0
    rows = []
    free = free_scenario("default", "peak", args, arm, report)[0]
    rows.append(free)
    for path, size in (("spline", 8), ("spline", 16), ("family", 4)):
        got = scenario("default", "peak", args, arm, report, path, size)
        rows.append(got[0])
        fbs = [r for r in got if r["solver"].startswith("fbswarm")]
        rows.append(fbs[-1])  # the hybrid fb.plan (the local stage alone with --quick)
    rows = rows[:1] + [r for r in rows[1:] if r["solver"].startswith("ipopt")] + \
        [r for r in rows[1:] if r["solver"].startswith("fbswarm")]
    return rows


SIDE = [("path", "path", 10, "{}"), ("solver", "solver", 14, "{}"), ("peak_deg", "peak deg", 8, "{:.3f}"),
        ("node_peak_deg", "node peak", 9, "{:.3f}"), ("final_deg", "final deg", 9, "{:.2e}"),
        ("feas", "feas", 5, "{}"), ("ee_m", "ee err m", 8, "{:.1e}"), ("rate_exc", "rate exc", 8, "{:.1e}"),
        ("time_s", "time s", 7, "{:.2f}"), ("setup_s", "build s", 7, "{:.1f}"), ("status", "ipopt status", 12, "{}")]


def check(arm, args):
    """The CasADi physics against fbswarm: trajectory, final attitude, base position, ee pose."""
    prob = make_problem(THETA0, THETAF, 2)
    cp = CasadiProblem(arm, THETA0, prob.target, 2, args.steps, args.grid)
    rng = np.random.default_rng(7)
    lo, hi = prob.bounds
    xs = {"straight": prob.straight(), "random": lo + (hi - lo) * rng.random(len(lo))}
    tp, tq = (np.array(v).ravel() for v in cp.pose(ca.DM(THETAF))[:2])
    print(f"target: |p - fbswarm| {np.abs(tp - prob.target[0]).max():.1e} m, "
          f"|q - fbswarm| {min(np.abs(tq - prob.target[1]).max(), np.abs(tq + prob.target[1]).max()):.1e}")
    worst = worst_traj = 0.0
    for label, x in xs.items():
        t = np.linspace(0, TF, 301)
        mine = [np.array(v).T for v in cp.at(t / TF)(x)]
        mine[1], mine[2] = mine[1] / TF, mine[2] / TF ** 2
        ref = prob.trajectory(x).evaluate(t)
        dtraj = max(np.abs(m - np.asarray(r)).max() for m, r in zip(mine, ref))
        roll = fb.rollout(prob.robot, prob.trajectory(x), steps=4000)
        Qf, bp, ep, eq = (np.array(v).ravel() for v in cp.outputs(x)[:4])
        def rv(q):  # rotation vector
            s_ = np.linalg.norm(q[1:])
            return 2 * np.arctan2(s_, q[0]) / max(s_, 1e-300) * q[1:]
        qd = lambda a, b: min(np.abs(a - b).max(), np.abs(a + b).max())
        d = {"traj": dtraj, "rotvec": np.abs(rv(Qf) - rv(roll.base_quat[-1])).max(),
             "base_pos": np.abs(bp - roll.base_pos[-1]).max(), "ee_pos": np.abs(ep - roll.ee_pos[-1]).max(),
             "ee_quat": qd(eq, roll.ee_quat[-1]),
             "angle": abs(rot_angle(Qf)[0] - prob.terms(x)["attitude_change_rad"])}
        worst = max(worst, *(d[k] for k in d if k != "traj"))
        worst_traj = max(worst_traj, dtraj)
        print(f"{label:8s}: final rotation {math.degrees(rot_angle(Qf)[0]):.6f} deg (fbswarm "
              f"{math.degrees(prob.terms(x)['attitude_change_rad']):.6f}), node peak "
              f"{math.degrees(rot_angle(np.array(cp.outputs(x)[4]).T).max()):.4f} deg; max |diff|: "
              + ", ".join(f"{k} {v:.1e}" for k, v in d.items()))
    print("  (traj: θ, θ̇, θ̈ against trajectory(x).evaluate; rotvec, base_pos, ee_pos, ee_quat: final "
          "values against a 4000-step fbswarm rollout; angle: against prob.terms, 32 Magnus6 steps)")
    # Convergence of the Magnus steps on the straight path (reference: fbswarm, 4000 steps).
    print(f"our Magnus6 ({args.steps} steps in the check above) on the straight path, step study:")
    x = xs["straight"]
    ref = prob.trajectory(x)
    q_ref = fb.rollout(prob.robot, ref, steps=4000).base_quat[-1]
    for n_steps in (8, 16, 32, 64):
        c2 = CasadiProblem(arm, THETA0, prob.target, 2, n_steps, 4)
        q = np.array(c2.outputs(x)[0]).ravel()
        err = min(np.abs(q - q_ref).max(), np.abs(q + q_ref).max())
        print(f"  {n_steps:4d} steps: max |Q_f - Q_f,ref| {err:.2e}")
    # The spline family: our Cox–de Boor basis under the sine map against fbswarm's trajectory.
    for M in (8, 16):
        sp = make_problem(THETA0, THETAF, M - 1, segments=M)
        cs = CasadiProblem(arm, THETA0, sp.target, M - 1, args.steps, 4, basis=spline_basis(M))
        lo, hi = sp.bounds
        x = lo + (hi - lo) * rng.random(len(lo))
        t = np.linspace(0, TF, 1001)
        mine = [np.array(v).T / TF ** o for o, v in enumerate(cs.at(t / TF)(x))]
        dtraj = max(np.abs(m - np.asarray(r)).max() for m, r in zip(mine, sp.trajectory(x).evaluate(t)))
        worst_traj = max(worst_traj, dtraj)
        print(f"spline M={M:2d}, random x: max |θ, θ̇, θ̈ − fbswarm's| {dtraj:.1e}")
    # The free path: fbswarm's straight path (the sine map of the quintic blend, not a
    # polynomial) interpolated by the Hermite knots, N = 30; the NLP's own 60 steps and the
    # dense check (numpy Magnus6 on fbswarm's momentum map) against fbswarm's rollout.
    fp = FreePath(arm, THETA0, prob.target, 30, 2, 60)
    traj = prob.trajectory(xs["straight"])
    path = lambda taus: [np.asarray(v).T * TF ** o for o, v in enumerate(traj.evaluate(taus * TF))]
    w = fp.start(THETAF, path=path)
    d = dense_free_check(fp, w, prob, 10)
    roll = fb.rollout(prob.robot, traj, steps=4000)
    q_nlp = np.array(fp.ends(w))[:, -1]
    dq = min(np.abs(q_nlp - roll.base_quat[-1]).max(), np.abs(q_nlp + roll.base_quat[-1]).max())
    fb_final = math.degrees(prob.terms(xs["straight"])["attitude_change_rad"])
    fb_peak = math.degrees(float(rot_angle(roll.base_quat).max()))
    print(f"free path N=30 (60 steps), fbswarm's straight path at the knots: |Q_f − fbswarm's| {dq:.1e}; "
          f"dense check (300 steps): peak {d['peak_deg']:.9f} deg (fbswarm {fb_peak:.9f}), final "
          f"{d['final_deg']:.9f} deg (fbswarm {fb_final:.9f}), ee {d['ee_m']:.1e} m (fbswarm "
          f"{prob.feasibility(xs['straight'])['ee_position_m']:.1e} m)")
    worst = max(worst, dq, math.radians(abs(d["final_deg"] - fb_final)))
    ok = worst < 1e-6 and worst_traj < 1e-12
    print(f"check: worst physics difference {worst:.1e} (at most 1e-6), trajectory {worst_traj:.1e} "
          f"(at most 1e-12): {'OK' if ok else 'FAILED'}")
    return ok


COLUMNS = [  # key, header, width, format
    ("scenario", "scenario", 8, "{}"), ("path", "path", 10, "{}"), ("objective", "obj", 5, "{}"),
    ("solver", "solver", 14, "{}"), ("obj_deg", "obj deg", 9, "{:.3e}"),
    ("final_deg", "final deg", 9, "{:.2e}"), ("peak_deg", "peak deg", 8, "{:.3f}"),
    ("feas", "feas", 5, "{}"), ("ee_m", "ee err m", 8, "{:.1e}"), ("rate_exc", "rate exc", 8, "{:.1e}"),
    ("time_s", "time s", 7, "{:.2f}"), ("ratio", "ratio", 6, "{:.1f}"), ("status", "ipopt status", 12, "{}")]


STATUS = {"Solve_Succeeded": "solved", "Solved_To_Acceptable_Level": "acceptable",
          "Infeasible_Problem_Detected": "infeasible", "Maximum_Iterations_Exceeded": "max_iter"}


def table(report, columns=COLUMNS):
    print(" ".join(f"{h:>{w}s}" for _, h, w, _ in columns))
    for r in report:
        cells = ["" if r.get(k) is None else fmt.format(r[k]) for k, _, _, fmt in columns]
        cells[-1] = STATUS.get(cells[-1], cells[-1])
        print(" ".join(f"{c:>{w}s}" for c, (_, _, w, _) in zip(cells, columns)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="default,k4,other", help="comma list of " + ",".join(SCENARIOS))
    ap.add_argument("--objective", choices=("final", "peak", "both"), default="both")
    ap.add_argument("--K", type=int, default=None, help="shape terms per joint for every scenario")
    ap.add_argument("--starts", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=32, help="Magnus6 steps of the CasADi rollout")
    ap.add_argument("--grid", type=int, default=150, help="rate-limit samples")
    ap.add_argument("--margin", type=float, default=0.0,
                    help="shrink the sampled rate limits by this relative margin")
    ap.add_argument("--peak-steps", type=int, default=2000, help="fbswarm rollout steps for the peak")
    ap.add_argument("--hessian", choices=("exact", "lbfgs"), default="exact",
                    help="IPOPT's Hessian: exact (CasADi AD) or limited-memory BFGS")
    ap.add_argument("--tol", type=float, default=1e-10, help="IPOPT tol")
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--per-start", action="store_true", help="a table row per IPOPT start")
    ap.add_argument("--quick", action="store_true", help="default scenario, 2 starts, no hybrid")
    ap.add_argument("--check", action="store_true", help="only check the CasADi physics against fbswarm")
    ap.add_argument("--path", choices=("family", "spline", "free"), default="family",
                    help="IPOPT's path: the joint family (K terms), fbswarm's spline family (M = "
                         "--segments) or free piecewise quintic Hermite paths (N = --segments)")
    ap.add_argument("--segments", type=int, default=None,
                    help="spline segments M (default 8) or free-path segments N (default 30)")
    ap.add_argument("--per-segment", type=int, default=2, help="free path: Magnus6 steps per segment")
    ap.add_argument("--dense-per-segment", type=int, default=40,
                    help="free path: steps per segment of the independent dense check")
    ap.add_argument("--free-starts", type=int, default=4,
                    help="free path: the straight path and this many − 1 perturbed ones")
    ap.add_argument("--perturb", type=float, default=0.2,
                    help="free path: std (rad) of the perturbed starts' two shape coefficients per joint")
    ap.add_argument("--free-rates", choices=("sampled", "hull"), default="sampled",
                    help="free path: limits on ceil(grid/N) samples per segment, or on the Bernstein "
                         "hull of θ, θ', θ'' per segment (holds everywhere)")
    ap.add_argument("--clearance", type=float, default=None,
                    help="fbswarm's clearance (m) in its problems; default fbswarm's (0.05); --side uses 0")
    ap.add_argument("--box", choices=("local", "swarm"), default="local",
                    help="IPOPT's box on x: fbswarm's local stage's (default) or its swarm's")
    ap.add_argument("--side", action="store_true",
                    help="the default task, peak: IPOPT free N, spline M = 8, 16, family K = 4 beside fb.plan")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    arm = Arm(fb.Robot.default().to_dict())
    if args.check:
        return 0 if check(arm, args) else 1
    if args.quick:
        args.scenarios, args.starts = "default", min(args.starts, 2)
        args.free_starts = min(args.free_starts, 2)
    names = args.scenarios.split(",")
    for nm in names:
        if nm not in SCENARIOS:
            ap.error(f"unknown scenario {nm!r}")
    objectives = ("final", "peak") if args.objective == "both" else (args.objective,)
    report: list[dict] = []
    t0 = time.perf_counter()
    if args.side:
        side = side_by_side(args, arm, report)
        print()
        table(side, SIDE)
        print(f"\nThe default task (cartesian, t_f = {TF:g} s), peak objective, final <= {FINAL_ROTATION_DEG:g} deg, "
              f"target exact, rate limits, no clearance. IPOPT rows: the best of its starts (time = the sum "
              f"of the solves; build s apart); fbswarm rows: fb.plan{' (local stage, --quick)' if args.quick else ''} "
              f"with starts = {args.starts}, time = its own elapsed. peak: a fine fbswarm rollout "
              f"({args.peak_steps} steps), or for the free path a dense rollout on fbswarm's momentum map "
              f"({args.dense_per_segment} steps per segment); node peak: at the NLP's Magnus step ends. feas: "
              f"fbswarm's check of the plan, or for the free path the dense check (fbswarm's tolerances, "
              f"rates on 100 samples per segment).\ntotal run time {time.perf_counter() - t0:.1f} s")
    else:
        for nm in names:
            for obj in objectives:
                if args.path == "free":
                    free_scenario(nm, obj, args, arm, report)
                else:
                    scenario(nm, obj, args, arm, report, args.path, args.segments)
        print()
        table(report)
        print(f"\nIPOPT 'best/N' rows: time = the sum of the N solves (building the NLP apart), status of the "
              f"best start; ratio = IPOPT time / that fbswarm plan's time. feas, rate exc (relative, exact "
              f"peaks), final and peak (fine rollout) are all fbswarm's evaluation of each plan"
              + ("" if args.path != "free" else "; for the free path they come from the dense check "
                 "(a numpy Magnus6 rollout on fbswarm's momentum map, fb.kinematics for the pose)")
              + f".\ntotal run time {time.perf_counter() - t0:.1f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"args": vars(args), "rows": report}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
