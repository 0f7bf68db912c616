"""Bode validation figure of the Oustaloup filters (issue 4 item 3).

For alpha in {0.5, 0.75, -0.1}: magnitude and phase of the plain Oustaloup
filter (Wen eqs. 28-29), the improved filter (Xue; docs/design.md §9.6; for alpha < 0 the
stable s^(1+alpha)/s construction the FOFPID uses) and the discrete improved
filter (bilinear on zpk, --dt-s), against the ideal s^alpha (20 alpha log10 w dB,
90 alpha deg), and their errors. Writes ``oustaloup_bode.png`` (responses) and
``oustaloup_bode_errors.png`` (errors) into ``--out`` and prints the error table.

    ./with-venv python tools/plot_oustaloup.py --out runs/oustaloup
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pusupu_force_ctrl.oustaloup import (SosFilter, band_regions, bode_error, fractional_zpk,  # noqa: E402
                                         oustaloup_zpk, zpk_freqresp)

ALPHAS = (0.5, 0.75, -0.1)
BAND = (1e-2, 1e2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--dt-s", type=float, default=1e-3, help="control period of the discrete filter [s]")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    w_all = np.logspace(-3, math.log10(0.5 * math.pi / args.dt_s), 800)
    wb, wh = BAND
    fig, axes = plt.subplots(2, len(ALPHAS), figsize=(15, 8), sharex=True)
    efig, eaxes = plt.subplots(2, len(ALPHAS), figsize=(15, 8), sharex=True)
    w_band, masks = band_regions(BAND)
    print(f"{'alpha':>6} {'filter':<10} {'region':<10} {'max |dB|':>9} {'max |deg|':>9}")
    for col, a in enumerate(ALPHAS):
        filters = {"plain": oustaloup_zpk(a, BAND), "improved": fractional_zpk(a, BAND)}
        disc = SosFilter(*filters["improved"], args.dt_s)
        ax_m, ax_p = axes[0, col], axes[1, col]
        ax_m.semilogx(w_all, 20 * a * np.log10(w_all), "k--", lw=1.2, label=r"ideal $s^\alpha$")
        ax_p.semilogx(w_all, np.full_like(w_all, 90 * a), "k--", lw=1.2)
        for (label, zpk), style in zip(filters.items(), ("C0-", "C1-")):
            h = zpk_freqresp(*zpk, w_all)
            ax_m.semilogx(w_all, 20 * np.log10(np.abs(h)), style, label=label)
            ax_p.semilogx(w_all, np.degrees(np.unwrap(np.angle(h))), style)
            me, pe = bode_error(*zpk, a, w_all)
            eaxes[0, col].semilogx(w_all, me, style, label=label)
            eaxes[1, col].semilogx(w_all, pe, style)
            bm, bp = bode_error(*zpk, a, w_band)
            for region in ("low_edge", "mid", "high_edge", "band"):
                m = masks[region]
                print(f"{a:>6} {label:<10} {region:<10} {np.abs(bm[m]).max():>9.3f} {np.abs(bp[m]).max():>9.2f}")
        hd = disc.freqresp(w_all)
        ax_m.semilogx(w_all, 20 * np.log10(np.abs(hd)), "C2:", lw=2, label=f"improved, discrete dt={args.dt_s:g} s")
        ax_p.semilogx(w_all, np.degrees(np.unwrap(np.angle(hd))), "C2:", lw=2)
        title = rf"$\alpha$ = {a}" + (r" (built as $s^{1+\alpha}/s$)" if a < 0 else "")
        ax_m.set_title(title)
        eaxes[0, col].set_title(title)
        for ax in (ax_m, ax_p, eaxes[0, col], eaxes[1, col]):
            ax.axvspan(wb, wh, color="0.93", zorder=0)
            ax.grid(True, which="both", alpha=0.3)
        ax_m.set_ylabel("magnitude [dB]")
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel("w [rad/s]")
        eaxes[0, col].axhline(20 * (a if a > 0 else 1 + a) * math.log10(0.9), color="C1", ls=":", lw=1,
                              label="(d/b)^order")
        eaxes[0, col].set_ylabel("magnitude error [dB]")
        eaxes[1, col].set_ylabel("phase error [deg]")
        eaxes[1, col].set_xlabel("w [rad/s]")
        eaxes[0, col].set_ylim(-3, 3)
        eaxes[1, col].set_ylim(-40, 40)
        ax_m.legend(fontsize=8)
        eaxes[0, col].legend(fontsize=8)
    fig.suptitle("Oustaloup filters vs ideal s^alpha (band [1e-2, 1e2] rad/s shaded; N = 4, b = 10, d = 9)")
    efig.suptitle("Errors against ideal s^alpha (band shaded)")
    for f, name in ((fig, "oustaloup_bode.png"), (efig, "oustaloup_bode_errors.png")):
        f.tight_layout()
        f.savefig(out / name, dpi=110)
        print("wrote", out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
