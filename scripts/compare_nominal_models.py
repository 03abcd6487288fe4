"""The paper scenario's ARC with each nominal model: what the Pinocchio-derived default changes.

Prints one table row per nominal model (tracking after 1 s, peak torque, max rho_hat, outcome)
through `delta_arc.studies.compare.markdown_table`, and the largest gap between the
``pinocchio-lumped`` and ``lumped`` (closed-form) runs over the whole log. Metrics only (no
timing), so the output is reproducible. Controllers side by side are ``delta-arc compare``.

Usage:
    python scripts/compare_nominal_models.py [--duration 10]
"""

from __future__ import annotations

import argparse
import sys

import delta_arc as da
from delta_arc.studies.compare import markdown_table

MODELS = ("pinocchio-lumped", "lumped", "pinocchio-distributed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    base = da.load_scenario("paper").with_overrides({"run.duration": args.duration})
    print(f"paper scenario, {args.duration:g} s, ARC with each nominal model\n")
    results, rows = {}, []
    for model in MODELS:
        results[model] = da.run(base.with_overrides({"controller.nominal_model": model}))
        summary = results[model].summary
        status = "diverged" if summary["diverged"] else "ok"
        rows.append({**summary, "controller": model, "status": status})
    print(markdown_table(rows, MODELS).replace("| controller |", "| nominal model |", 1))
    a, b = results["pinocchio-lumped"].log, results["lumped"].log
    gap = abs(a["delta"] - b["delta"]).max()
    tau = abs(a["tau"] - b["tau"]).max()
    print(f"pinocchio-lumped vs lumped over the run: max |delta| gap {gap:.2g} rad, "
          f"max |tau| gap {tau:.2g} N m")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
