"""Imaging on inputs of kinds the earlier validation did not cover, against synthetic truth.

An adversarial pass over what real footage may bring: camera roll, defocus, laser
speckle, hot/dead pixels and glints, vignetting, a bright patch over the disk, an
occluder and gaps, a disk running off the frame, a fading or doubled line, colour
frames with a red or green laser, float frames in counts, 16-bit PNG/TIFF folders, a
multi-page TIFF, videos at other frame rates, tiny and large frames, straight and
strongly curved lines, mirrored set-ups. Each kind: a few frames of C-shapes
(a*kappa in 0, 1, -1.5 unless said) on 256 x 256 px, 100 um/px, disk radius 114 px,
sheet at 45 degrees, noise sigma 3; the worst |delta(a kappa)|, that over the budget
max(2 %, 0.01), the largest |delta| / reported error bar (z) and the reasons of the
flagged frames.

Writes the "## Imaging: inputs of unseen kinds" section of docs/validation.md.

Run: ``python benchmarks/validate_imaging_unseen.py`` (about half a minute;
``--no-docs`` only prints).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
from _docs import replace_section

from imaging import extract_kappa, open_frames
from imaging import synthetic as S
from imaging.extract import ExtractOptions, measure_frame
from imaging.geometry import Geometry

ROOT = Path(__file__).resolve().parents[1]
A = 11.4e-3
UM = 100.0
GEO = Geometry.from_degrees(UM, 45.0)
AKS = (0.0, 1.0, -1.5)


def small(ak, seed, height=None, **kw):
    args = {"shape": (256, 256), "um_per_px": UM, "disk_radius_px": 114, "noise_sigma": 3,
            "rng": np.random.default_rng(seed)}
    args.update(kw)
    return S.render_frame(height or S.c_shape(ak / A), **args)


def _line_only(ak, seed, **kw):
    """(frame without noise, the same without any laser line, truth)."""
    f, tr = small(ak, seed, noise_sigma=0, **kw)
    b, _ = small(ak, seed, noise_sigma=0, line_peak=0, background_line_peak=0, **kw)
    return f.astype(float), b.astype(float), tr


def _u8(img, seed):
    img = img + np.random.default_rng(seed + 7).normal(0, 3, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- the kinds
def rolled(deg):
    def fn(ak, s):
        f, tr = small(ak, s)
        M = cv2.getRotationMatrix2D((127.5, 127.5), deg, 1.0)
        return cv2.warpAffine(f, M, (256, 256), flags=cv2.INTER_CUBIC,
                              borderMode=cv2.BORDER_REPLICATE), tr
    return fn


def speckle(grain):
    def fn(ak, s):
        f, b, tr = _line_only(ak, s)
        sp = cv2.GaussianBlur(np.random.default_rng(100 + s).exponential(1.0, f.shape),
                              (0, 0), grain)
        return _u8(b + (f - b) * sp / sp.mean(), s), tr
    return fn


def hot_pixels(ak, s):
    f, tr = small(ak, s)
    idx = np.random.default_rng(200 + s).integers(0, f.size, f.size // 500)
    f.flat[idx[: idx.size // 2]] = 255
    f.flat[idx[idx.size // 2:]] = 0
    for x, y in ((60, 90), (190, 160), (100, 200), (140, 60), (118, 170)):
        cv2.circle(f, (x, y), 2, 255, -1)  # saturated glints, two next to the line
    return f, tr


def vignette(strength):
    def fn(ak, s):
        f, b, tr = _line_only(ak, s)
        y, x = np.mgrid[:256, :256]
        return _u8(f * (1 - strength * (np.hypot(x - 128, y - 128) / 181) ** 2), s), tr
    return fn


def bright_patch(ak, s):
    f, tr = small(ak, s)
    f[:, 230:] = 255  # brighter than the line, over part of the rim and of the line
    f[:40, :] = 250
    return f, tr


def glare(ak, s):
    f, tr = small(ak, s)
    y, x = np.mgrid[:256, :256]
    g = 250 * np.exp(-((x - 150) ** 2 + (y - 90) ** 2) / (2 * 15 ** 2))
    return np.clip(f + g, 0, 255).astype(np.uint8), tr


def gap(r0, r1):
    def fn(ak, s):
        g, tr = small(ak, s)
        f, _ = small(ak, s, line_peak=0.0, background_line_peak=0)
        g[r0:r1] = f[r0:r1]
        return g, tr
    return fn


def occluder(ak, s):
    f, tr = small(ak, s)
    cv2.rectangle(f, (0, 150), (255, 160), 20, -1)
    return f, tr


def fading(width):
    def fn(ak, s):
        f, b, tr = _line_only(ak, s)
        prof = np.exp(-0.5 * (((np.arange(256) - 127.5) / 114) / width) ** 2)[:, None]
        return _u8(b + (f - b) * prof, s), tr
    return fn


def doubled(off_px, rel):
    def fn(ak, s):
        f, b, tr = _line_only(ak, s)
        g, _ = small(ak, s, noise_sigma=0, line_offset_m=off_px * UM * 1e-6)
        return _u8(f + rel * (g - b), s), tr
    return fn


def colour(ch):
    def fn(ak, s):
        f, b, tr = _line_only(ak, s)
        bgr = np.stack([b, b, b], -1)
        bgr[..., ch] += f - b
        return _u8(bgr, s), tr
    return fn


def as_float(scale, offset=0.0):
    def fn(ak, s):
        f, tr = small(ak, s)
        return f.astype(np.float32) * scale - offset, tr
    return fn


def flipped(rows):
    def fn(ak, s):
        f, tr = small(ak, s)
        return np.ascontiguousarray(f[::-1] if rows else f[:, ::-1]), tr
    return fn


def measure_kind(fn, opts=None, aks=AKS, seeds=1, expect_sign=1.0):
    worst = ratio = zmax = 0.0
    n_ok = 0
    flags = {}  # one example per kind of reason
    for j in range(seeds):
        for i, ak in enumerate(aks):
            f, tr = fn(ak, 10 * j + i)
            m = measure_frame(f, opts or ExtractOptions(GEO))
            if not m.ok:
                why = m.reason.split(";")[0]
                flags.setdefault(why.split(":")[0].split(" (")[0], why)
                continue
            n_ok += 1
            d = (m.fit.kappa_per_m - expect_sign * tr.kappa_per_m) * A
            worst = max(worst, abs(d))
            ratio = max(ratio, abs(d) / max(0.02 * abs(tr.kappa_per_m) * A, 0.01))
            zmax = max(zmax, abs(d) / (m.fit.kappa_err_per_m * A))
    return n_ok, len(aks) * seeds, worst, ratio, zmax, sorted(flags.values())


def kinds():
    G = GEO
    return [
        ("camera roll 5 deg, no --roll", rolled(5), None, {}),
        ("camera roll 10 deg, no --roll", rolled(10), None, {}),
        ("camera roll 10 deg, --roll 10", rolled(10), ExtractOptions(G, roll_deg=10), {}),
        ("camera roll 20 deg, no --roll", rolled(20), None, {}),
        ("camera roll -20 deg, --roll -20", rolled(-20), ExtractOptions(G, roll_deg=-20), {}),
        ("camera roll 30 deg, --roll 30", rolled(30), ExtractOptions(G, roll_deg=30), {}),
        ("defocus: blur 4 px (sigma 4.3)", lambda ak, s: small(ak, s, blur_sigma_px=4), None,
         {}),
        ("blur 4 px, --line-sigma 4.3", lambda ak, s: small(ak, s, blur_sigma_px=4),
         ExtractOptions(G, line_sigma_px=4.3), {}),
        ("blur 8 px (sigma 8.1, FWHM 19 px)", lambda ak, s: small(ak, s, blur_sigma_px=8),
         None, {}),
        ("blur 8 px, --line-sigma 8.1", lambda ak, s: small(ak, s, blur_sigma_px=8),
         ExtractOptions(G, line_sigma_px=8.1), {}),
        ("laser speckle, grain 1.5 px (5 seeds)", speckle(1.5), None, {"seeds": 5}),
        ("laser speckle, grain 0.7 px (5 seeds)", speckle(0.7), None, {"seeds": 5}),
        ("hot/dead pixels (0.2 %), 5 saturated glints", hot_pixels, None, {}),
        ("vignetting, corners at 15 %", vignette(0.85), None, {}),
        ("bright patch (255) over a third of the rim", bright_patch, None, {}),
        ("glare spot (250) on the line", glare, None, {}),
        ("occluder: dark rod across the line", occluder, None, {}),
        ("gap of 20 rows in the line", gap(100, 120), None, {}),
        ("gap of 40 rows (> R/4)", gap(100, 140), None, {}),
        ("disk off the left edge (centre col 60)",
         lambda ak, s: small(ak, s, disk_centre_px=(60, 127.5)), None, {}),
        ("disk off the top edge (centre row 100)",
         lambda ak, s: small(ak, s, disk_centre_px=(127.5, 100)), None, {}),
        ("disk centre near the top (row 40)",
         lambda ak, s: small(ak, s, disk_centre_px=(127.5, 40)), None, {}),
        ("a quarter of the disk in view",
         lambda ak, s: small(ak, s, disk_centre_px=(20, 20)), None, {}),
        ("line fading along (Gaussian sheet, 0.35 R)", fading(0.35), None, {}),
        ("doubled line 6 px apart, 0.9 as bright", doubled(6, 0.9), None, {}),
        ("light disk (180) on a dark background (30), uneven light",
         lambda ak, s: small(ak, s, disk_level=180, background_level=30, line_peak=70,
                             gradient=(0.2, -0.2)), None, {}),
        ("BGR, red laser, luminance", colour(2), None, {}),
        ("BGR, green laser, luminance", colour(1), None, {}),
        ("float32 in counts 0..255", as_float(1.0), None, {}),
        ("float32, 12-bit counts minus a background", as_float(16.0, 300.0), None, {}),
        ("64 x 48 px, disk radius 20 px",
         lambda ak, s: small(ak, s, shape=(48, 64), disk_radius_px=20), None, {}),
        ("2048 x 1536 px, disk radius 700 px",
         lambda ak, s: small(ak, s, shape=(1536, 2048), disk_radius_px=700,
                             um_per_px=UM * 114 / 700),
         ExtractOptions(Geometry.from_degrees(UM * 114 / 700, 45)), {"aks": (1.0, -1.5)}),
        ("straight line (a kappa = 0), 3 seeds", lambda ak, s: small(0.0, s), None,
         {"aks": (0.0, 0.0, 0.0)}),
        ("strongly curved (a kappa = 3, -3, 5)", lambda ak, s: small(ak, s), None,
         {"aks": (3.0, -3.0, 5.0)}),
        ("disk tilted 45 deg along the line",
         lambda ak, s: small(ak, s, height=S.c_shape(ak / A, tilt_y=1.0)), None, {}),
        ("sheet at 75 deg", lambda ak, s: small(ak, s, laser_angle_deg=75),
         ExtractOptions(Geometry.from_degrees(UM, 75)), {}),
        ("upside-down camera (rows flipped)", flipped(True), None, {}),
        ("mirrored (columns flipped), --flip-sign", flipped(False),
         ExtractOptions(Geometry.from_degrees(UM, 45, flip_sign=True)), {}),
    ]


def jpeg(quality):
    def fn(ak, s):
        f, tr = small(ak, s)
        _, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, quality])
        return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), tr
    return fn


def coverage_rows(n=24):
    """RMS and largest |z| = |delta kappa| / error bar over ``n`` frames per kind."""
    out = []
    for name, fn in (("independent noise (sigma 3)", lambda ak, s: small(ak, s)),
                     ("laser speckle, grain 1.5 px", speckle(1.5)),
                     ("laser speckle, grain 0.7 px", speckle(0.7)),
                     ("JPEG quality 75", jpeg(75)),
                     ("blur 4 px", lambda ak, s: small(ak, s, blur_sigma_px=4))):
        z = []
        for i in range(n):
            ak = (0.0, 0.8, -1.2)[i % 3]
            f, tr = fn(ak, 1000 + i)
            m = measure_frame(f, ExtractOptions(GEO))
            if m.ok:
                z.append((m.fit.kappa_per_m - tr.kappa_per_m) / m.fit.kappa_err_per_m)
        z = np.asarray(z)
        out.append((name, z.size, float(np.sqrt(np.mean(z * z))), float(np.abs(z).max())))
    return out


def file_rows(tmp: Path):
    """Files through :func:`open_frames` and :func:`extract_kappa`: (kind, worst, fps)."""
    aks = (0.0, 0.8, -1.2, 1.5)
    truth = [small(ak, i)[1].kappa_per_m * A for i, ak in enumerate(aks)]
    out = []

    def run(name, src, **kw):
        df = extract_kappa(open_frames(src, **{k: v for k, v in kw.items() if k == "channel"}),
                           um_per_px=UM, laser_angle_deg=45, radius_m=A)
        d = np.abs(df["a_kappa"].to_numpy() - truth)
        fps = df.attrs.get("fps")
        out.append((name, int(df["ok"].sum()), len(df), float(np.nanmax(d)),
                    "-" if fps is None else f"{fps:g}", int(df["bit_depth"].iloc[0])))

    for ext in ("png", "tif"):
        d = tmp / f"f16{ext}"
        d.mkdir()
        for i, ak in enumerate(aks):
            cv2.imwrite(str(d / f"img_{i:03d}.{ext}"), small(ak, i, bit_depth=12)[0])
        run(f"folder of 16-bit {ext.upper()} (12-bit data)", d)
    cv2.imwritemulti(str(tmp / "stack.tif"),
                     [small(ak, i, bit_depth=16)[0] for i, ak in enumerate(aks)])
    run("multi-page 16-bit TIFF", tmp / "stack.tif")
    f8 = [small(ak, i)[0] for i, ak in enumerate(aks)]
    S.write_video(tmp / "v.avi", f8, fps=250.0)
    run("AVI (MJPG) at 250 fps", tmp / "v.avi")
    S.write_video(tmp / "v2.avi", f8, fps=29.97, fourcc="FFV1")
    run("AVI (FFV1) at 29.97 fps", tmp / "v2.avi")
    S.write_video(tmp / "v.mp4", f8, fps=60.0, fourcc="mp4v")
    run("MP4 (mp4v) at 60 fps", tmp / "v.mp4")
    d = tmp / "red"
    d.mkdir()
    for i, ak in enumerate(aks):
        cv2.imwrite(str(d / f"c{i}.png"), colour(2)(ak, i)[0])
    run("BGR PNG, red laser, --channel red", d, channel="red")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-docs", action="store_true", help="print only")
    args = ap.parse_args(argv)
    lines = [
        "Produced by `python benchmarks/validate_imaging_unseen.py` (tests in",
        "`tests/test_imaging_unseen.py`). C-shapes a·κ ∈ {0, 1, −1.5} unless said, 256 × 256",
        "px, 100 µm/px, disk radius 114 px, sheet at 45°, noise σ = 3; budget max(2 %, 0.01);",
        "z = largest |Δ| / reported error bar; flags: the reasons of the frames not measured.",
        "",
        "| input kind | measured | worst \\|Δ(a·κ)\\| | / budget | max z | flagged as |",
        "|---|---|---|---|---|---|",
    ]
    for name, fn, opts, kw in kinds():
        n_ok, n, worst, ratio, zmax, flags = measure_kind(fn, opts, **kw)
        num = (f"{worst:.1e} | {ratio:.2f} | {zmax:.1f}" if n_ok else "— | — | —")
        lines.append(f"| {name} | {n_ok}/{n} | {num} | {'; '.join(flags) or '—'} |")
    lines += ["", "Error-bar coverage (24 frames each, a·κ ∈ {0, 0.8, −1.2}; RMS z ≈ 1 when the",
              "reported `kappa_err_per_m` is the actual scatter):", "",
              "| frames | measured | RMS z | max \\|z\\| |", "|---|---|---|---|"]
    for name, n, rms, zmax in coverage_rows():
        lines.append(f"| {name} | {n}/24 | {rms:.2f} | {zmax:.1f} |")
    lines += ["", "Files (a·κ ∈ {0, 0.8, −1.2, 1.5}, through `open_frames` and `extract_kappa`):",
              "", "| source | measured | worst \\|Δ(a·κ)\\| | fps read | bit depth |",
              "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for name, n_ok, n, worst, fps, bits in file_rows(Path(tmp)):
            lines.append(f"| {name} | {n_ok}/{n} | {worst:.1e} | {fps} | {bits} |")
    lines.append("")
    text = "\n".join(lines) + "\n" + NOTES
    print(text)
    if not args.no_docs:
        replace_section(ROOT / "docs" / "validation.md", "## Imaging: inputs of unseen kinds",
                        text, header="# Validation\n")
    return 0


NOTES = """\
**What this pass fixed.** Figures before: this script's frames measured by the
`imaging/` of commit 7cbea88 (`git archive 7cbea88 imaging | tar -x -C OLD`, then
`measure_kind` / `coverage_rows` imported from this script with `PYTHONPATH=OLD`;
kinds that need no new option).

| input kind (before) | measured | worst \\|Δ(a·κ)\\| | / budget | max z | flagged as |
|---|---|---|---|---|---|
| disk centre near the top (row 40) | 3/3 | 2.4e-01 | 8.1 | 780 | — |
| a quarter of the disk in view | 2/3 | 1.1e-01 | 5.7 | 145 | line does not span the disk |
| bright patch over a third of the rim | 3/3 | 2.9e-03 | 0.10 | 15 | — |
| camera roll 10 deg | 3/3 | 9.4e-02 | 3.1 | 9.4 | — |
| laser speckle, grain 1.5 px (5 seeds) | 15/15 | 4.3e-03 | 0.21 | 5.4 | — |
| blur 8 px, line sigma 8.1 | 0/3 | — | — | — | no disk: radius 114 px too small for the margin |
| float32 in counts 0..255 | 0/3 | — | — | — | no disk: frame has no contrast |
| light disk on a dark background | 0/3 | — | — | — | no disk: dark region fills the frame |

* *A disk running off the frame* was the centroid and area of its visible part: with
  the centre at row 40 the line was measured at a centre 27 px off, a·κ off by 0.24
  with an error bar of 3e-4 (z = 780), with a quarter of the disk in view by 0.11
  (z = 145); with the disk cut at the left edge κ survived
  but the centre column, hence the height, was 17.5 px off. Now the circle through the
  visible outline (`imaging.disk`, `cut_by_edge`), rays leaving the frame before the
  rim dropped; a frame whose line cannot reach both sides says `line does not span
  the disk (the disk runs off the frame)`, one with under 40 % of the rim in view
  `no disk: disk cut by the frame edge (…)`.
* *A bright patch over a third of the rim* pulled the least-squares rim circle 2.8 px
  (a·κ off 3e-3 at z = 15); when more than a tenth of the rim points lie over 1.5 px
  off the least-squares circle, they now go through a least-median circle first.
* *Camera roll* is not a disk tilt: a parabola x(y) through a rotated parabola reads
  the wrong curvature (rows above). `roll_deg` / `--roll` rotates the points into the
  sheet's frame before the fit; the table's new `line_angle_deg` of a flat target (or
  the disk at rest) gives the roll, `sheetlab inspect` prints it, and `extract` warns
  when the median line angle exceeds 2° with no roll set. From about 20° the rotated
  parabola's residuals fail the runs test: such frames are flagged `kink or step: …
  (the line leans +23 degrees: a camera roll? set the roll)`.
* *Correlated errors along the line* (speckle, JPEG blocks): the fit's error bar
  assumed independent rows; RMS z over the 24 frames of the coverage table was 2.46
  (speckle, grain 1.5 px), 1.78 (grain 0.7 px) and 1.60 (JPEG 75). The error bars now carry the variance inflation
  1 + 2 Σ ρ_k of the residuals' significant autocorrelations (coverage table above;
  independent noise: 1.11 before and after).
* *A defocused line* (sigma 8 px) with the default `line_sigma_px` was flagged `too few
  line points` / `no line on the disk`; it now says `line wider than assumed (sigma
  about 8.1 px, line sigma 1.5 px): …` (the line's sigma is measured from its FWHM in
  every frame, column `line_sigma_est_px`, and `extract` warns), and with
  `--line-sigma 8.1` it is measured: the rim margin is `min(3k, k + 10)` instead of
  3k = 9 sigma, which had left no disk (`radius 114 px too small for the margin`).
  The default margin (line sigma 1.5) is unchanged.
* *Float frames in counts* (a 32-bit TIFF of a 12-bit camera, background-subtracted)
  were read as 0..1, clipped flat and flagged `no disk: frame has no contrast`; their
  full scale is now the smallest standard one that holds their maximum.
* *A light disk on a dark background* was `no disk: dark region fills the frame` (the
  background's outline is the frame's); when no round dark region is found the light
  region is tried (`Disk.light`, its rim refined as a fall). Its bright side under
  uneven light outshone the line in the orientation test, which now runs on a white
  top-hat of the frame.
* `--channel red-excess` on a grey scene (a red line on a dark disk, grey background)
  shows only the laser, so no disk is found; the flag's hint now says so and points
  to `--channel red` (measured as above).

Residuals that are smooth along the line because the shape is not a parabola (a
rolled camera without `--roll`, a saddle) are correlated too, so the error bar now
also grows with such a misfit: the 10° roll's a·κ error of 0.09 is at z = 2, not 9.
In "Imaging on real footage" the 13 px of Otsu's threshold under uneven light is the
centroid of its dark region; that region runs into the dim corner and off the frame,
so since this pass the unrefined estimate is the circle through its visible outline
(0.5 px off; the refined one 0.3 px, as before).

**Left as they are.** A disk of radius 20 px in a 64 × 48 frame is flagged `no disk:
radius 20 px too small for the margin` (the margin keeps the 15 px line window off the
rim; `margin_px` overrides it). Strong curvature plus a 30° roll makes the line run
along the rows near one end, where a per-row search cannot follow it: flagged `line
does not span the disk`. A wider line is measured with a small systematic error from
the blur itself (z up to 3–4 at blur 8 px, within the budget). Interlaced video,
rolling shutter and non-square pixels were not tried.
"""


if __name__ == "__main__":
    sys.exit(main())
