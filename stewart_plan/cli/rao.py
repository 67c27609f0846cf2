"""``stewart-plan rao``: 6-DOF response amplitude operators of a vessel (capytaine BEM).

::

    stewart-plan rao VESSEL.toml [-o OUT] [--jobs N] [--no-cache] [--no-figures] [--quiet]

Reads a vessel file (:mod:`stewart_plan.bem.vessel`), solves the radiation and
diffraction problems with capytaine (cached by the hull's fingerprint), and writes
``OUT/rao.csv`` (every heading; :mod:`stewart_plan.bem.table`), ``OUT/rao.json`` (hull,
mass properties, hydrostatics, natural periods) and ``OUT/rao_<dof>.png``.  Exit 0, or
2 on bad input (including a missing capytaine: ``pip install -e ".[bem]"``); files are
written only once everything is computed, into a stage committed with a
``manifest.json``.
"""
from __future__ import annotations

import time

from ..errors import input_error
from ..files import check_output_dir, staged_output


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rao", help="vessel RAOs from the BEM solver capytaine (needs the [bem] extra)",
        description="Compute a vessel's 6-DOF response amplitude operators (amplitude and "
                    "phase against period and heading) with capytaine: radiation and "
                    "diffraction, hydrostatics, the equation of motion, natural periods. "
                    "Writes rao.csv (a [base] rao_file table with a heading_deg column), "
                    "rao.json and one PNG per DOF. With [rao] forward_speed_m_s, at that "
                    "speed (capytaine's forward speed, at each encounter frequency). Needs "
                    "pip install -e \".[bem]\".")
    p.add_argument("vessel", metavar="VESSEL.toml", help="vessel file ([hull], [rao] tables)")
    p.add_argument("-o", "--out", default="out", metavar="OUT",
                   help="output folder (default: out)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes (default 1: one process whose BEM kernels run on "
                        "every core; N > 1 splits the periods over N processes)")
    p.add_argument("--no-cache", action="store_true",
                   help="solve again even if this hull's solution is cached (and refresh the cache)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run, stale_outputs=None)


def _summary(result, elapsed: float) -> str:
    v, h = result.vessel, result.hydro
    hs = h.hydrostatics
    T = result.natural_periods
    lines = [
        f"vessel {v.name}: {v.kind}"
        + (f" {v.length_m:g} x {v.beam_m:g} m, draft {v.draft_m:g} m" if v.kind == "box" else
           f" {v.mesh_file}"),
        f"  mass {result.mass_kg:.4g} kg (displacement {hs.displacement_kg:.4g} kg), "
        f"GM_T {hs.GM_transverse_m:.3f} m, GM_L {hs.GM_longitudinal_m:.1f} m",
        f"  natural periods{' (encounter)' if result.forward_speed_m_s else ''}: heave "
        f"{T.heave_s:.2f} s, roll {T.roll_s:.2f} s, pitch {T.pitch_s:.2f} s",
        f"  {len(v.periods_s)} periods {v.periods_s[0]:g}-{v.periods_s[-1]:g} s x "
        f"{len(v.headings_deg)} headings"
        + (f" (+{len(result.mirrored_rad)} mirrored)" if result.mirrored_rad else "")
        + f", {h.n_panels} panels: "
        + (f"from the cache ({elapsed:.2f} s)" if h.cached else f"solved in {elapsed:.1f} s"),
    ]
    if result.forward_speed_m_s:
        fs = result.summary()["forward_speed"]
        lines.append(f"  forward speed {result.forward_speed_m_s:g} m/s: each period and heading "
                     f"solved at its encounter frequency (tau = U omega_e / g up to "
                     f"{fs['tau_max']:.2f}"
                     + ("; above 1/4 capytaine's forward-speed model is a rough estimate"
                        if fs["tau_max"] > 0.25 else "") + "); rows are wave periods")
    return "\n".join(lines)


def run(args) -> int:
    from ..bem.output import OUTPUT_FILES, write_rao_outputs
    from ..bem.solve import compute_raos, require_capytaine
    from ..bem.vessel import load_vessel

    if args.jobs < 1:
        raise input_error(f"expected a number of processes >= 1, got {args.jobs}", key="--jobs")
    vessel = load_vessel(args.vessel)
    check_output_dir(args.out)
    args.stale_outputs = OUTPUT_FILES
    t0 = time.perf_counter()
    try:
        result = compute_raos(vessel, n_jobs=args.jobs, progress=not args.quiet,
                              cache=not args.no_cache)
    except ImportError:  # pragma: no cover - require_capytaine turns it into an input error
        require_capytaine()
        raise
    elapsed = time.perf_counter() - t0
    # a stage committed with a manifest, as `run` does: never a mix of two runs
    with staged_output(args.out, OUTPUT_FILES) as stage:
        written = write_rao_outputs(result, stage.path, figures=not args.no_figures)
    if not args.quiet:
        print(_summary(result, elapsed))
        print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0
