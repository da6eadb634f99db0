"""Experiments behind ``python -m fbswarm compare`` and ``reproduce``."""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from fbswarm import config as _config
from fbswarm import output, planning, plotting
from fbswarm.errors import FbswarmError

#: The paper's methods (pure swarm, its column order), then hybrid planning and a multi-start
#: local solve without the swarm.
SWARM_METHODS = ("qpso", "pso", "sapso", "iqpso", "iqpso_continuous")
METHODS = SWARM_METHODS + ("hybrid", "local")
LABELS = {"qpso": "QPSO", "pso": "PSO", "sapso": "SAPSO", "iqpso": "IQPSO",
          "iqpso_continuous": "IQPSO (continuous eq 33)", "hybrid": "IQPSO + SQP (hybrid)",
          "local": "SQP multi-start"}
#: Each row's plan method, optimizer options and whether the swarm's best is refined.
VARIANTS: dict[str, tuple[str, dict[str, Any], bool]] = {
    "iqpso_continuous": ("iqpso", {"schedule": "continuous"}, False),
    "hybrid": ("iqpso", {}, True),
    "local": ("local", {}, True),
}

#: Table 5: time of one planning run (30 × 100), MATLAB, seconds.
PAPER_TABLE5 = {"qpso": 16.931, "pso": 21.750, "sapso": 16.463, "iqpso": 16.174}
#: Eq 36–39: the best fitness each method found (QPSO's is not printed in the source).
PAPER_FITNESS = {"iqpso": 1.223010798218512e-10, "qpso": None, "pso": 1.614561098924839e-8,
                 "sapso": 0.001045522740319}
#: Figures 6, 8, 10, 12: final base quaternion (scalar first) the paper reports.
PAPER_QUAT = {
    "iqpso": [1.000000000000000, -0.000000060486705, -0.000000055551370, 0.000000025741104],
    "qpso": [0.999999999998799, 0.000001894650367, 0.000000896566092, 0.000000506153035],
    "pso": [0.999999999970260, 0.000007323764193, 0.000000485141535, 0.000002545858789],
    "sapso": [0.999996687432307, 0.000754961397235, -0.001174026294713, 0.002185046791830],
}

#: Figures 5, 7, 9, 11: final base position the paper reports (m; absolute, from an origin the
#: paper does not give, so only its changes between methods compare with our travel). The
#: PSO value lost a component in the source.
PAPER_POS = {
    "iqpso": [-0.000000033621718, -0.081296045086891, -0.188036992457903],
    "qpso": [-0.000002614389786, -0.081290281543783, -0.188036781531653],
    "pso": [-0.000002082241332, None, -0.188038015952370],
    "sapso": [0.000670871333624, -0.081591602625149, -0.187924872794062],
}


def _fmt(v: float | None) -> str:
    if v is None or not np.isfinite(v):
        return "—"
    return f"{v:.4g}" if 1e-3 <= abs(v) < 1e4 else f"{v:.4e}"


def compare(cfg: _config.Config, runs: int, progress: bool = True,
            methods: tuple[str, ...] = METHODS) -> dict[str, Any]:
    """The methods on one scenario, ``runs`` seeds each (seeds cfg.seed, cfg.seed + 1, …):
    the four swarms alone (the paper's method), hybrid planning and a multi-start local solve.
    A config that does not state its ``clearance`` is compared in the paper's setting,
    without one (the paper's robot has no body)."""
    from tqdm import tqdm

    if cfg.clearance is None:
        cfg = dataclasses.replace(cfg, clearance=0.0)
    base_seed = 0 if cfg.seed is None else cfg.seed
    problem = planning.PlanningProblem.from_config(cfg)
    out: dict[str, Any] = {"problem": problem, "config": cfg, "runs": runs, "methods": {}}
    bar = tqdm(total=runs * len(methods), desc=f"compare {cfg.problem}", unit="run", disable=None)
    try:
        for m in methods:
            base, extra, refine = VARIANTS.get(m, (m, {}, False))
            options = {**(cfg.options if base == cfg.method else {}), **extra}
            results = []
            for k in range(runs):
                res = planning.plan(problem, method=base, seed=base_seed + k, popsize=cfg.popsize,
                                    maxiter=cfg.maxiter, options=options or None, refine=refine)
                results.append(res)
                bar.update(1)
            out["methods"][m] = results
    finally:
        bar.close()
    return out


def best_plan(results: list[planning.PlanResult]) -> planning.PlanResult:
    """The feasible plan that turns the base least, else the one of least fitness."""
    feasible = [r for r in results if r.feasible]
    if feasible:
        return min(feasible, key=lambda r: r.terms["attitude_change_rad"])
    return min(results, key=lambda r: r.fitness)


def compare_rows(cmp: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for m, results in cmp["methods"].items():
        fit = np.array([r.fitness for r in results])
        att = np.degrees([r.terms["attitude_change_rad"] for r in results])
        pos = np.array([r.terms["position_change_m"] for r in results]) * 1e3
        times = np.array([r.result.elapsed for r in results])
        best = best_plan(results)
        rows.append({
            "method": LABELS[m],
            "runs": len(results),
            "time_s_median": float(np.median(times)),
            "paper_time_s": PAPER_TABLE5.get(m),
            "fitness_best": float(fit.min()),
            "fitness_median": float(np.median(fit)),
            "fitness_worst": float(fit.max()),
            "attitude_deg_best_plan": float(np.degrees(best.terms["attitude_change_rad"])),
            "attitude_deg_median": float(np.median(att)),
            "position_mm_median": float(np.median(pos)),
            "ee_error_mm_best_plan": float(best.terms["ee_position_error_m"] * 1e3),
            "feasible_runs": int(sum(r.feasible for r in results)),
            "attitude_deg_best_feasible": float(min(
                (np.degrees(r.terms["attitude_change_rad"]) for r in results if r.feasible),
                default=float("nan"))),
            "best_seed": best.seed,
            "best_x": best.x.tolist(),
        })
    return rows


def compare_markdown(cmp: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    cfg = cmp["config"]
    paper = cfg.problem == "paper"
    head = (f"{cfg.problem} problem, {cmp['runs']} seeds per method, M = {cfg.popsize}, "
            f"N = {cfg.maxiter}, t_f = {cfg.tf:g} s. Time: optimizer time of one run "
            f"(median) on this machine" + ("; the paper's Table 5 is MATLAB." if paper else "."))
    cols = ["method", "time (s)"] + (["paper time (s)"] if paper else []) + [
        "best F", "median F", "worst F", "base rotation, best plan (deg)", "median (deg)",
        "base travel median (mm)", "feasible runs", "base rotation, best feasible (deg)"]
    lines = [head, "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = [r["method"], f"{r['time_s_median']:.3f}"]
        if paper:
            cells.append("—" if r["paper_time_s"] is None else f"{r['paper_time_s']:.3f}")
        cells += [_fmt(r["fitness_best"]), _fmt(r["fitness_median"]), _fmt(r["fitness_worst"]),
                  _fmt(r["attitude_deg_best_plan"]), _fmt(r["attitude_deg_median"]),
                  _fmt(r["position_mm_median"]), f"{r['feasible_runs']}/{r['runs']}",
                  _fmt(r["attitude_deg_best_feasible"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def compare_figures(cmp: dict[str, Any], out: Path, stem: str = "compare") -> list[Path]:
    best = []
    for m, results in cmp["methods"].items():
        r = best_plan(results)
        best.append((LABELS[m], r.rollout))
    title = f"{cmp['config'].problem} problem: best plan of each method"
    paths = [plotting.attitude_figure(best, out / f"{stem}_attitude.png", title),
             plotting.position_figure(best, out / f"{stem}_position.png", title)]
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for m, results in cmp["methods"].items():
        if "best" not in results[0].result.history:  # no swarm: the multi-start local solve
            continue
        curves = np.array([np.asarray(r.result.history["best"]) for r in results])
        med = np.median(curves, axis=0)
        lo, hi = np.percentile(curves, [25, 75], axis=0)
        it = np.arange(len(med))
        ax.semilogy(it, np.maximum(med, 1e-300), label=LABELS[m])
        ax.fill_between(it, np.maximum(lo, 1e-300), np.maximum(hi, 1e-300), alpha=0.2)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best fitness (median, IQR)")
    ax.set_title(f"{cmp['config'].problem} problem: convergence")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    paths.append(plotting.save_png(fig, out / f"{stem}_convergence.png"))
    return paths


def write_compare(cmp: dict[str, Any], out: Path, stem: str = "compare") -> tuple[str, list[Path]]:
    out.mkdir(parents=True, exist_ok=True)
    rows = compare_rows(cmp)
    md = compare_markdown(cmp, rows)
    buf = io.StringIO()
    keys = [k for k in rows[0] if k != "best_x"]
    buf.write(",".join(keys) + "\n")
    for r in rows:
        buf.write(",".join(str(r[k]) for k in keys) + "\n")
    output.atomic_write(out / f"{stem}.csv", buf.getvalue())
    output.atomic_write(out / f"{stem}.md", md + "\n")
    output.atomic_write(out / f"{stem}.json", json.dumps(rows, indent=2) + "\n")
    return md, compare_figures(cmp, out, stem)


def cmd_compare(args: argparse.Namespace) -> int:
    cfg = _config.load(args.config) if args.config else _config.Config()
    if args.runs < 1:
        raise ValueError(f"--runs: must be at least 1, got {args.runs}")
    # The output place is checked before the runs, which may take long, not after them.
    out = output.prepare_folder(args.out or (cfg.out_dir + "_compare"),
                                ["compare.csv", "compare.md", "compare.json", "compare_attitude.png",
                                 "compare_position.png", "compare_convergence.png",
                                 *(["compare.gif"] if getattr(args, "animate", False) else [])])
    cmp = compare(cfg, args.runs)
    md, pngs = write_compare(cmp, out)
    print(md)
    print(f"\nwrote {out}/compare.csv, compare.md, compare.json and {len(pngs)} PNGs")
    if getattr(args, "animate", False):
        from fbswarm.animate import animate

        best = best_plan([r for results in cmp["methods"].values() for r in results])
        print(f"wrote {animate(best, out / 'compare.gif', straight=True)}")
    return 0


# ----------------------------------------------------------------------------------------
# reproduce: every experiment of the paper in one report
# ----------------------------------------------------------------------------------------

DEGENERATE = """\
**Eq 25 as printed is degenerate.** The paper's family fixes the final joint angles through β
(θ_i(t_f) = α_i1 sin(β_i0 + β_i5 t_f⁵/6) + α_i2), so eq 15 (θ(t_f) = θ_d) cannot also hold, and
its fitness F = ‖δq_b‖/J_q + ‖δp_b‖/J_p + L_θ̇/J_θ̇ + L_θ̈/J_θ̈ has no task term: it is minimised
by β = 0 — the arm does not move and F = 0. The paper's "optimal" β (1e-9 … 1e-5) are swarms
converging to that point, which is why its base barely moves in Figures 5–12. We reproduce the
problem faithfully (`paper`) and show beside it the two well-posed problems a user needs:
`joint` (fixed start and goal, the swarm shapes the path) and `cartesian` (an end-effector
target at t_f)."""


def _paper_eq_table(cmp: dict[str, Any]) -> str:
    lines = ["| method | paper's F | our best F | paper's final base quaternion | ours (best plan) | "
             "paper's final base position (m) | our base travel (mm) |",
             "|---|---|---|---|---|---|---|"]
    for m, results in cmp["methods"].items():
        r = best_plan(results)
        q = r.rollout.base_quat[-1]
        if m not in PAPER_QUAT:
            continue
        pp = ", ".join("?" if v is None else f"{v:.4g}" for v in PAPER_POS[m])
        lines.append(f"| {LABELS[m]} | {_fmt(PAPER_FITNESS[m])} | {_fmt(r.fitness)} | "
                     f"({', '.join(f'{v:.3g}' for v in PAPER_QUAT[m])}) | ({', '.join(f'{v:.3g}' for v in q)}) | "
                     f"({pp}) | {r.terms['position_change_m'] * 1e3:.4g} |")
    return "\n".join(lines)


def _image(rel: str, caption: str) -> str:
    return f"![{caption}]({rel})\n\n*{caption}*\n"


def cmd_reproduce(args: argparse.Namespace) -> int:
    from fbswarm import function_experiment

    # Checked before the first experiment starts, not after it.
    for name in ("runs", "runs_functions"):
        if getattr(args, name) < 1:
            raise FbswarmError(f"--{name.replace('_', '-')}", f"must be at least 1, got {getattr(args, name)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    sections = ["# fbswarm: reproduction of the paper's experiments", "",
                "Every table and figure of the paper, computed by `python -m fbswarm reproduce` "
                "on this machine, with the paper's figures beside ours where it prints them. "
                "The paper's times are MATLAB's; ours are the Rust core's.", "", DEGENERATE, ""]

    # Tables 3, 4 and Figure 2.
    fargs = argparse.Namespace(runs=args.runs_functions, dim=10, popsize=30, maxiter=100,
                               out=str(out / "functions"))
    function_experiment.main(fargs)
    sections += ["## Tables 3 and 4: test functions (D = 10, M = 30, N = 100)", ""]
    for name in ("table3.md", "table4.md"):
        sections += [(out / "functions" / name).read_text(), ""]
    for png in sorted((out / "functions").glob("*.png")):
        sections.append(_image(f"functions/{png.name}", png.stem.replace("_", " ")))

    # Table 5, eq 36–39, Figures 5–12: the paper's problem.
    scenarios = [
        ("paper", "paper problem (eq 25 as printed)", _config.Config(problem="paper", thetaf=None, tf=10.0)),
        ("joint", "joint problem (well-posed: fixed start and goal, t_f = 10 s, one shape term)",
         _config.Config(problem="joint", tf=10.0, shape_terms=1)),
        ("joint_slow", "joint problem over t_f = 30 s with two shape terms",
         _config.Config(problem="joint", tf=30.0, shape_terms=2, maxiter=200)),
        ("cartesian", "cartesian problem (end-effector target at t_f = 30 s, two shape terms)",
         _config.Config(problem="cartesian")),
    ]
    for stem, title, cfg in scenarios:
        # The paper's problem with the paper's method; the well-posed ones with every method.
        cmp = compare(cfg, args.runs, methods=SWARM_METHODS if stem == "paper" else METHODS)
        md, pngs = write_compare(cmp, out / "planning", stem)
        sections += [f"## {title}", "", md, ""]
        if stem == "paper":
            sections += ["### Table 5 and eq 36–39", "",
                         "The paper's Table 5 time is one 30 × 100 planning run in MATLAB; ours "
                         "is the median optimizer time of one run above. Eq 36–39 beside our "
                         "best plans:", "", _paper_eq_table(cmp), ""]
            straight = cmp["problem"].terms(np.zeros(cmp["problem"].dim))
            sections += [f"At β = 0 (no motion) the fitness is exactly {straight['fitness']:g}: "
                         "every method's F above is the distance the swarm still has to go to "
                         "that point.", ""]
        if stem.startswith("joint"):
            straight = cmp["problem"].terms(cmp["problem"].straight())
            best = min((r for rs in cmp["methods"].values() for r in rs), key=lambda r: r.fitness)
            sections += [f"The straight path (c = 0) turns the base by "
                         f"{np.degrees(straight['attitude_change_rad']):.4g}°; the best plan by "
                         f"{np.degrees(best.terms['attitude_change_rad']):.4g}° "
                         f"(factor {straight['attitude_change_rad'] / best.terms['attitude_change_rad']:.3g}).", ""]
        for png in pngs:
            sections.append(_image(f"planning/{png.name}", f"{title}: {png.stem.split('_')[-1]}"))
        sections.append(f"Figures 5–12 analogue: base attitude and position of each method's best "
                        f"plan are in `planning/{stem}_attitude.png` and `planning/{stem}_position.png`.\n")
    sections.append(f"\nTotal time of this report: {time.perf_counter() - t_start:.0f} s.\n")
    output.atomic_write(out / "report.md", "\n".join(sections))
    print(f"wrote {out / 'report.md'}")
    return 0
