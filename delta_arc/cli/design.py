"""``delta-arc design``: the fuzzy optimal design of the robust gain gamma (Table 2)."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import add_json_option, check_png_path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``design``."""
    p = sub.add_parser(
        "design",
        help="fuzzy optimal design of the robust gain gamma (Table 2)",
        description=(
            "Lyapunov constants, the omegas w1..w6, the optimal robust gain gamma_opt, J_min and "
            "the Theorem 4 bound for one weight set, or the paper's Table 2 beside the computed "
            "values."
        ),
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--beta",
        nargs=3,
        type=float,
        metavar=("B1", "B2", "B3"),
        default=(1.0, 1.0, 1.0),
        help="weighting factors beta1 beta2 beta3, each > 0 (default: 1 1 1)",
    )
    which.add_argument(
        "--table2", action="store_true", help="the paper's Table 2 beside the computed values"
    )
    p.add_argument(
        "--mode",
        choices=("paper", "full"),
        default="paper",
        help="paper: rho's fuzzy mean and the paper's D[V0] (reproduces Table 2); "
        "full: D-operation over the fuzzy rho with V0 from the initial state (default: paper)",
    )
    p.add_argument(
        "--kappa0",
        default="0.1",
        metavar="K",
        help="bound on |M| [kg m^2]: a number (paper: 0.1), or 'path' / 'workspace' to compute "
        "it from the nominal model over the paper's path or the reachable workspace",
    )
    add_json_option(p)
    p.add_argument("--plot", metavar="FILE", help="write a PNG of J(gamma) and its parts")
    p.set_defaults(func=_cmd_design)


def _cmd_design(args: argparse.Namespace) -> int:
    import json

    from delta_arc import design
    from delta_arc.errors import ConfigError

    if args.plot:
        _check_plot_path(args.plot)
    if args.table2:
        if args.plot:
            raise ConfigError(
                "--plot", args.plot, "no --table2", "a plot shows one weight set: use --beta"
            )
        rows = design.compare_table2(mode=args.mode, kappa0=_kappa0(args.kappa0))
        if args.json:
            print(json.dumps([row.to_dict() for row in rows], indent=2))
        else:
            print(_format_table2(rows, args.mode))
        return 0
    result = design.design(args.beta, mode=args.mode, kappa0=_kappa0(args.kappa0))
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(_format_design(result))
    if args.plot:
        _plot_design(result, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0


def _check_plot_path(path: str) -> None:
    """--plot names a writable .png file, checked before the design is computed."""
    check_png_path(path, "--plot", "J.png")


def _kappa0(text: str) -> float:
    """--kappa0: a number, or the bound computed from the nominal model over path/workspace."""
    from delta_arc.errors import ConfigError

    if text in ("path", "workspace"):
        from delta_arc.dynamics.nominal import kappa0_estimates

        return kappa0_estimates()[text]
    try:
        return float(text)
    except ValueError:
        raise ConfigError("--kappa0", text, 'a number, "path" or "workspace"') from None


def _format_design(result) -> str:
    from delta_arc.design import OMEGA_NAMES, PAPER_D_V0, PAPER_OMEGAS

    c = result.constants
    beta = ", ".join(f"{b:g}" for b in result.weights.as_tuple())
    source = (
        "given (backed out of the paper's omegas)"
        if result.mode == "paper"
        else "D over rho of V(t0) from the initial state"
    )
    lines = [
        f"fuzzy optimal design, mode {result.mode}, beta = ({beta})",
        f"Lyapunov constants (kappa0 = {c.kappa0:g}, leakage bound {c.leakage_bound})",
        f"  A_bar    {c.a_bar:12.6g}",
        f"  Psi_bar  {c.psi_bar:12.6g}",
        f"  phi      {c.phi:12.6g}",
        f"  kappa    {c.kappa:12.6g}",
        f"D[V0]      {result.d_v0:12.6g}   {source}; paper's value {PAPER_D_V0:g}",
        f"omegas     {'computed':>12}  {'paper':>10}",
    ]
    for name, w, paper in zip(OMEGA_NAMES, result.omegas.as_tuple(), PAPER_OMEGAS, strict=True):
        lines.append(f"  {name}       {w:12.6g}  {paper:10g}")
    lines += [
        f"gamma_opt  {result.gamma_opt:12.6g}",
        f"J_min      {result.j_min:12.6g}   "
        f"(J1 = {result.j1:.6g}, J2 = {result.j2:.6g}, J3 = {result.j3:.6g})",
        f"Theorem 4 bound on gamma_opt {result.bound:.6g}",
    ]
    return "\n".join(lines)


def _format_table2(rows, mode: str) -> str:
    header = (
        f"{'(beta1, beta2, beta3)':<22}{'gamma_opt':>10}{'paper':>8}{'diff':>9}"
        f"{'J_min':>12}{'paper':>10}{'diff':>10}"
    )
    lines = [f"Table 2, mode {mode}: computed beside the paper's values", header]
    for row in rows:
        beta = "(" + ", ".join(f"{b:g}" for b in row.beta) + ")"
        lines.append(
            f"{beta:<22}{row.gamma_opt:10.4f}{row.paper_gamma_opt:8.2f}{row.gamma_diff:+9.4f}"
            f"{row.j_min:12.2f}{row.paper_j_min:10.2f}{100 * row.j_min_rel_diff:+9.3f}%"
        )
    return "\n".join(lines)


def _plot_design(result, path: str) -> None:
    from delta_arc import design

    try:
        import matplotlib
    except ImportError:  # a declared dependency, but keep the hint for trimmed installs
        from delta_arc.errors import DependencyError

        raise DependencyError("--plot needs matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    try:
        design.plot_performance_index(result, ax)
        fig.savefig(path, dpi=120)
    except OSError as exc:
        from delta_arc.errors import ConfigError

        raise ConfigError("--plot", path, "a writable PNG path", str(exc)) from None
    finally:
        plt.close(fig)
