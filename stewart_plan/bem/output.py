"""Files of ``stewart-plan rao``: ``rao.csv``, ``rao.json`` and the RAO plots."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import files
from .solve import file_degrees
from .table import DOFS, write_rao_csv

PLOT_FILES = tuple(f"rao_{d}.png" for d in DOFS)
OUTPUT_FILES = ("rao.csv", "rao.json") + PLOT_FILES
_NAMES = {"x": "surge x", "y": "sway y", "z": "heave z", "rx": "roll rx", "ry": "pitch ry",
          "rz": "yaw rz"}


def csv_comments(result) -> list[str]:
    v = result.vessel
    ref = ", ".join(f"{c:g}" for c in result.reference_point_m)
    out = [f"RAOs of vessel '{v.name}' ({v.description or v.kind}) from capytaine "
           f"{result.hydro.capytaine_version}; fingerprint {v.fingerprint()}",
           f"motion of the reference point (centre of gravity) [{ref}] m in the vessel frame "
           f"(origin on the waterline, x forward, y to port, z up)",
           "heading_deg: direction of wave travel relative to the vessel's x axis "
           "(0 following, 90 beam seas travelling to +y, 180 head seas)",
           "amplitudes per m of wave amplitude; phase_deg: lead over the wave elevation at the "
           "vessel frame's origin, q = a|H|cos(wt + eps + phase) for eta = a cos(wt + eps)"]
    U = float(result.forward_speed_m_s)
    if U:
        out.append(f"forward speed {U:g} m/s along +x (column forward_speed_m_s): rows are "
                   f"wave periods; the phase is the lead over the elevation the vessel meets, "
                   f"eta = a cos(we t + eps), we = w - k U cos(heading) the encounter "
                   f"frequency (negative: the vessel overtakes the wave); rao.json holds we")
    if result.mirrored_rad:
        out.append("headings " + ", ".join(f"{h:g}" for h in
                                           file_degrees(result.mirrored_rad, result.vessel))
                   + " deg: port/starboard mirror images of the computed ones")
    return out


def write_rao_outputs(result, outdir, figures: bool = True) -> list[Path]:
    """Write rao.csv, rao.json (and the PNG plots) into ``outdir``, each atomically."""
    out = Path(outdir)
    written = []
    write_rao_csv(out / "rao.csv", file_degrees(result.headings_rad, result.vessel),
                  result.periods_s, result.rao,
                  csv_comments(result), forward_speed_m_s=result.forward_speed_m_s)
    written.append(out / "rao.csv")
    files.write_json_atomic(out / "rao.json", result.summary())
    written.append(out / "rao.json")
    if figures:
        written += save_rao_plots(result, out)
    return written


def save_rao_plots(result, outdir) -> list[Path]:
    """One PNG per DOF: amplitude and phase against period, one line per heading."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    out = Path(outdir)
    amp = result.amplitude()
    ph = result.phase_deg()
    T = result.periods_s
    heads = file_degrees(result.headings_rad, result.vessel)
    mirrored_deg = file_degrees(result.mirrored_rad, result.vessel)
    cmap = plt.get_cmap("viridis")
    written = []
    # at speed the natural periods are encounter periods: not on this wave-period axis
    nat = {} if result.forward_speed_m_s else result.natural_periods.to_dict()
    for j, d in enumerate(DOFS):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
        scale, unit = (1.0, "m/m") if j < 3 else (180 / math.pi, "deg/m")
        for i, b in enumerate(heads):
            mirrored = any(np.isclose(b, m) for m in mirrored_deg)
            style = dict(color=cmap((b % 360) / 360.0), lw=1.4,
                         ls="--" if mirrored else "-")
            a1.plot(T, amp[i, j] * scale, label=f"{b:g}°", **style)
            a2.plot(T, ph[i, j], **style)
        for name, t in nat.items():
            if math.isfinite(t) and T[0] <= t <= T[-1]:
                for a in (a1, a2):
                    a.axvline(t, color="0.6", lw=0.8, ls=":")
                a1.annotate(f"T_{name} {t:.1f} s", (t, a1.get_ylim()[1]), rotation=90,
                            va="top", ha="right", fontsize=7, color="0.4")
        a1.set_ylabel(f"amplitude [{unit}]")
        a2.set_ylabel("phase [deg]")
        a2.set_ylim(-180, 180)
        a2.set_yticks(range(-180, 181, 90))
        a2.set_xlabel("wave period [s]")
        at = f" at {result.forward_speed_m_s:g} m/s" if result.forward_speed_m_s else ""
        a1.set_title(f"{result.vessel.name}: {_NAMES[d]} RAO at the centre of gravity{at} "
                     f"(heading = wave travel vs x; dashed: mirrored)", fontsize=9)
        a1.legend(title="heading", fontsize=7, ncol=2, loc="upper right")
        for a in (a1, a2):
            a.grid(alpha=0.3)
        fig.tight_layout()
        p = out / f"rao_{d}.png"
        with files.atomic_open(p, "wb") as fh:
            fig.savefig(fh, format="png", dpi=110)
        plt.close(fig)
        written.append(p)
    return written
