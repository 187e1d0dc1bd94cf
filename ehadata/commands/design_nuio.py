"""``ehadata design-nuio``: design one NUIO's gains by the LMI of docs/model.md §5.4.6.

Prints H, K, R (scaled units: mm, mm/s, bar), the error eigenvalues at γ = 0, the range of
their real parts over γ ∈ [-σ_n, 0], the solver and its status; ``--json FILE`` writes the
same (matrices as nested lists, eigenvalues as [re, im] pairs).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ehadata.commands import help_layout
from ehadata.observers.nuio_design import NuioVerification, design_nuio, verify_gains
from ehadata.observers.nuio_gains import NuioGains, scaled_model


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``design-nuio`` sub-command."""
    parser = subparsers.add_parser(
        "design-nuio", help="design NUIO gains H, K, R by LMI (needs ehadata[lmi])",
        description="Design one NUIO's gains H, K, R by the convex LMI of docs/model.md §5.4.6 and verify "
                    "them: prints H, K, R (scaled units: mm, mm/s, bar), the error eigenvalues and the solver "
                    "status.",
        **help_layout("ehadata design-nuio --sensor velocity --decay-rate 20 --json nuio_velocity.json"))
    parser.add_argument("--sensor", required=True, metavar="{position,velocity,pressure}",
                        help="sensor whose fault the NUIO estimates")
    parser.add_argument("--decay-rate", required=True, type=float, metavar="A",
                        help="required decay rate a >= 0 of the estimation error, s^-1")
    parser.add_argument("--decoupled", default=None, metavar="NAMES",
                        help="decoupled inputs, comma-separated subset of phi1,phi2,theta "
                             "containing theta (default: the sensor's maximal set)")
    parser.add_argument("--form", default="B", metavar="{A,B}",
                        help="B: polytopic (default); A: Lipschitz")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                        help="also write the gains and the verification to FILE")
    parser.set_defaults(func=run)


def _report(gains: NuioGains, check: NuioVerification) -> dict:
    return {
        "sensor": gains.sensor,
        "decoupled": list(gains.E_names),
        "design": gains.design,
        "decay_rate_per_s": gains.decay_rate,
        "solver": gains.solver,
        "status": gains.solver_status,
        "units": "scaled: x1 mm, x2 mm/s, x3 bar, f in the sensor's unit",
        "H": gains.H.tolist(),
        "K": gains.K.tolist(),
        "R": gains.R.tolist(),
        "eigenvalues": [[float(z.real), float(z.imag)] for z in gains.eigenvalues],
        "gamma_per_s": check.gamma.tolist(),
        "max_real_part_per_s": check.max_real_part.tolist(),
        "min_real_part_per_s": check.min_real_part.tolist(),
        "verified": check.passed,
    }


def run(args: argparse.Namespace) -> int:
    """Design, verify and print (and optionally save) the gains; return 0."""
    gains = design_nuio(args.sensor, args.decay_rate, decoupled=args.decoupled, form=args.form)
    check = verify_gains(gains, scaled_model(sensor=gains.sensor))
    with np.printoptions(precision=6, suppress=True, linewidth=100):
        print(f"NUIO {gains.sensor}: decoupled {','.join(gains.E_names)}, {gains.design}, "
              f"decay rate {gains.decay_rate:g} s^-1 (scaled units: mm, mm/s, bar)")
        print(f"solver: {gains.solver or 'none'}, status: {gains.solver_status}")
        for name in ("H", "K", "R"):
            print(f"{name} =\n{getattr(gains, name)}")
        print("eigenvalues of H A_g - K S (gamma = 0):",
              ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in gains.eigenvalues))
    print(f"real parts over gamma in [{check.gamma[0]:.4g}, 0] s^-1: "
          f"min {check.min_real_part.min():.6g}, max {check.max_real_part.max():.6g}")
    print(f"verification: {'passed' if check.passed else 'FAILED'} "
          f"(max|H - (I - R S)| = {check.consistency_error:.2g}, "
          f"max|H E| = {check.decoupling_error:.2g})")
    if args.json is not None:
        args.json.write_text(json.dumps(_report(gains, check), indent=2) + "\n")
    return 0
