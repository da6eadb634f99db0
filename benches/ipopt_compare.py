"""CasADi + IPOPT baseline for fbswarm's local planner, on the same planning problem.

What is compared
    The ``cartesian`` task (DESIGN §3) on the default robot, in the joint family with free final
    angles (DESIGN §2 item 3, §5): decision x = (θf_1..θf_n, c_11..c_1K, c_21..c_2K, ...),
    θ_i(τ) = α1_i sin u_i(τ) + α2_i, u_i = u0_i + (uf_i − u0_i) s(τ) + Σ_k c_ik b_k(τ).
    Constraints: end-effector position and attitude (vector part of q_target⁻¹ ⊗ q_ee) at t_f
    equal the target; joint rate limits; fbswarm's search box. Objectives: ``final``
    (½‖vec Q(t_f)‖², eq 4) and ``peak`` (min z with φ(t_k) ≤ z at every integration node and
    φ(t_f) ≤ 1e-4°, φ = 2 atan2(‖vec Q‖, |w|)). IPOPT (exact Hessian by CasADi's AD) is started
    from fbswarm's own multistart points (``multistart_starts(starts, seed)``), and the result is
    set beside ``fb.plan(method="local")`` and the default hybrid ``fb.plan``. Every plan, from
    either side, is then judged by fbswarm's checks: ``prob.feasibility`` (exact rate peaks,
    end-effector error), ``prob.terms`` (final rotation) and a fine fbswarm rollout (peak φ).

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
       [--K K] [--starts 6] [--seed 1] [--margin 0] [--per-start] [--quick] [--check] [--json FILE]
Scenarios: ``default`` (DESIGN §3, K = 2), ``k4`` (the same task, K = 4) and ``other``
(θ0 = (0.3, 0.2, −0.4, 0.8, 0.2, 0.3, −0.2), target reached by θf = (−0.6, 1.1, 0.5, 1.5, −0.3,
0.6, 0.9) with the base fixed, K = 2), all at t_f = 30 s with fbswarm's default box.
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
class CasadiProblem:
    def __init__(self, arm: Arm, theta0, target, K: int, steps: int, grid: int, tf: float = TF,
                 margin: float = 0.0):
        self.arm, self.K, self.N, self.tf = arm, K, steps, tf
        n = arm.n
        self.dim = n + n * K
        a1, a2 = (arm.hi - arm.lo) / 2, (arm.hi + arm.lo) / 2
        tau, x = ca.SX.sym("tau"), ca.SX.sym("x", self.dim)
        u0 = np.arcsin((np.asarray(theta0) - a2) / a1)
        uf = ca.asin((x[:n] - a2) / a1)
        s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
        u = u0 + (uf - u0) * s
        for k in range(K):
            bk = 64 * tau ** 3 * (1 - tau) ** 3 * (2 * tau - 1) ** k
            u = u + ca.vertcat(*[x[n + i * K + k] for i in range(n)]) * bk
        th = a1 * ca.sin(u) + a2
        dth = ca.jacobian(th, tau)
        ddth = ca.jacobian(dth, tau)
        self.traj = ca.Function("traj", [tau, x], [th, dth, ddth])  # τ-derivatives

        # One 6th-order Magnus step in τ on 3 Gauss nodes (Blanes, Casas & Ros), for the right
        # multiplication dQ/dτ = Q ⊗ A, A = (0, ω/2): the left-form formula with every
        # commutator negated; [a, b] of pure quaternions is 2 a × b.
        h = 1.0 / steps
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
        self.step = ca.Function("step", ins, [qmul(Q, qexp(v))])
        thq = ca.SX.sym("th", n)
        _, _, pe, qe = arm.frames(thq)
        self.pose = ca.Function("pose", [thq], [pe, qe, arm.mass_moment(thq)])
        self.c0 = np.array(self.pose(ca.DM(theta0))[2]).ravel()
        self.target_p, self.target_q = (np.asarray(v_, dtype=float) for v_ in target)

        # The trajectory at the Gauss nodes and on the rate grid: one SX function of x (sparse,
        # cheap derivatives); the attitude chain on top of it is an MX graph of step calls.
        g1 = 0.5 - math.sqrt(15) / 10
        nodes = np.array([[(k + g1) * h, (k + 0.5) * h, (k + 1 - g1) * h] for k in range(steps)]).ravel()
        at = lambda taus: [ca.horzcat(*c) for c in zip(*(self.traj(t, x) for t in taus))]
        th_n, dth_n, _ = at(nodes)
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


# ---------------------------------------------------------------- evaluation by fbswarm
def make_problem(theta0, thetaf, K, objective="final"):
    kw = dict(problem="cartesian", theta0=list(theta0), thetaf=list(thetaf), shape_terms=K, tf=TF)
    if objective == "peak":
        kw.update(objective="peak", final_rotation=FINAL_ROTATION_DEG)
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


def run_ipopt(cp, prob, objective, starts, args):
    """One IPOPT solve per start; the NLP (and its derivatives) is built once, timed apart."""
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": args.max_iter,
                                           "tol": args.tol, "sb": "yes"}}
    if args.hessian == "lbfgs":
        opts["ipopt"]["hessian_approximation"] = "limited-memory"
    t0 = time.perf_counter()
    solver, lbx, ubx, lbg, ubg = cp.solver(objective, *prob.bounds, opts)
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


def scenario(name, objective, args, arm, report):
    th0, thf, K = SCENARIOS[name]
    K = args.K or K
    fb_side = True
    try:
        prob = make_problem(th0, thf, K, objective)
    except TypeError:
        if objective != "peak":
            raise
        print(f"[{name}/{objective}] fbswarm peak objective not available")
        prob, fb_side = make_problem(th0, thf, K), False  # IPOPT still runs; fbswarm does not
    t0 = time.perf_counter()
    cp = CasadiProblem(arm, th0, prob.target, K, args.steps, args.grid, margin=args.margin)
    built = time.perf_counter() - t0
    starts = prob.core.multistart_starts(args.starts, args.seed)
    res, setup = run_ipopt(cp, prob, objective, starts, args)
    rows = []
    for r in res:
        rw = row(name, objective, f"ipopt#{r['start']}", r["x"], prob, args.peak_steps, r["secs"],
                 {k: r[k] for k in ("status", "iter", "node_peak_deg", "hess_share")})
        rows.append(rw)
        print(f"  [{name}/{objective} K={K}] start {r['start']}: {r['status']}, {r['iter']} it, "
              f"{r['secs']:.2f} s ({100 * r['hess_share']:.0f}% in the Hessian), objective "
              f"{rw['obj_deg']:.4g} deg (final {rw['final_deg']:.3g}, "
              f"peak {rw['peak_deg']:.4g}), exact rate excess {rw['rate_exc']:.1e}, ee {rw['ee_m']:.1e} m",
              flush=True)
    total = sum(r["secs"] for r in res)
    # IPOPT's own pick: a solve it reports as solved, then the least objective.
    best = dict(min(rows, key=lambda r: (r["status"] not in SOLVED, r["obj_deg"])),
                solver=f"ipopt best/{len(res)}", time_s=total, setup_s=built + setup, K=K)
    print(f"  [{name}/{objective} K={K}] IPOPT: {total:.1f} s over {len(res)} starts "
          f"(+ {built + setup:.1f} s to build the NLP and its derivatives)", flush=True)
    out = [best] + (rows if args.per_start else [])
    if fb_side:
        methods = [("fbswarm local", {"method": "local"})] + ([] if args.quick else [("fbswarm hybrid", {})])
        for label, kw in methods:
            t0 = time.perf_counter()
            pr = fb.plan(prob, seed=args.seed, starts=args.starts, **kw)
            rw = row(name, objective, label, pr.x, prob, args.peak_steps, float(pr.result.elapsed),
                     {"wall_s": time.perf_counter() - t0, "K": K})
            if hasattr(pr, "peak_rotation"):
                rw["fb_recorded_peak_deg"] = math.degrees(pr.peak_rotation)
            rw["ratio"] = total / rw["time_s"]
            out.append(rw)
    report.extend(out)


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
        mine = [np.array(v).T for v in cp.traj.map(len(t))(ca.DM(t / TF).T, x)]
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
    ok = worst < 1e-6 and worst_traj < 1e-12
    print(f"check: worst physics difference {worst:.1e} (at most 1e-6), trajectory {worst_traj:.1e} "
          f"(at most 1e-12): {'OK' if ok else 'FAILED'}")
    return ok


COLUMNS = [  # key, header, width, format
    ("scenario", "scenario", 8, "{}"), ("K", "K", 2, "{}"), ("objective", "obj", 5, "{}"),
    ("solver", "solver", 14, "{}"), ("obj_deg", "obj deg", 9, "{:.3e}"),
    ("final_deg", "final deg", 9, "{:.2e}"), ("peak_deg", "peak deg", 8, "{:.3f}"),
    ("feas", "feas", 5, "{}"), ("ee_m", "ee err m", 8, "{:.1e}"), ("rate_exc", "rate exc", 8, "{:.1e}"),
    ("time_s", "time s", 7, "{:.2f}"), ("ratio", "ratio", 6, "{:.1f}"), ("status", "ipopt status", 12, "{}")]


STATUS = {"Solve_Succeeded": "solved", "Solved_To_Acceptable_Level": "acceptable",
          "Infeasible_Problem_Detected": "infeasible", "Maximum_Iterations_Exceeded": "max_iter"}


def table(report):
    print(" ".join(f"{h:>{w}s}" for _, h, w, _ in COLUMNS))
    for r in report:
        cells = ["" if r.get(k) is None else fmt.format(r[k]) for k, _, _, fmt in COLUMNS]
        cells[-1] = STATUS.get(cells[-1], cells[-1])
        print(" ".join(f"{c:>{w}s}" for c, (_, _, w, _) in zip(cells, COLUMNS)))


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
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    arm = Arm(fb.Robot.default().to_dict())
    if args.check:
        return 0 if check(arm, args) else 1
    if args.quick:
        args.scenarios, args.starts = "default", min(args.starts, 2)
    names = args.scenarios.split(",")
    for nm in names:
        if nm not in SCENARIOS:
            ap.error(f"unknown scenario {nm!r}")
    objectives = ("final", "peak") if args.objective == "both" else (args.objective,)
    report: list[dict] = []
    t0 = time.perf_counter()
    for nm in names:
        for obj in objectives:
            scenario(nm, obj, args, arm, report)
    print()
    table(report)
    print(f"\nIPOPT 'best/N' rows: time = the sum of the N solves (building the NLP apart), status of the "
          f"best start; ratio = IPOPT time / that fbswarm plan's time. feas, rate exc (relative, exact "
          f"peaks), final and peak (fine rollout) are all fbswarm's evaluation of each plan.\n"
          f"total run time {time.perf_counter() - t0:.1f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"args": vars(args), "rows": report}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
