"""Write the SYNTHETIC Motive CSV exports of this folder (run: python make_synthetic_motive.py).

Not recorded data: the files imitate the layout of real OptiTrack Motive exports (see
``src/softshape/io/motive.py`` for the sources) around a closed-form motion, so that tests can
check the reader against the formula. See README.md for the geometry.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).resolve().parent

RATE_HZ = 120.0
N_FRAMES = 12
ARC_S_MM = (0.0, 30.0, 60.0, 90.0)  # marker arc lengths from the base
BASE_MM = (120.0, 35.0, -80.0)  # base marker, Motive frame (Y up)
KAPPA_MAX_PER_M = 20.0
OCCLUDED = {(5, 2), (6, 2)}  # (frame, marker): marker M3 hidden in frames 5 and 6


def marker_mm(k: int, m: int) -> tuple[float, float, float]:
    """Marker ``m`` at frame ``k``: a planar arc in Motive's XY plane, bending towards +X."""
    kappa = KAPPA_MAX_PER_M * k / (N_FRAMES - 1) / 1000.0  # 1/mm
    s = ARC_S_MM[m]
    if kappa == 0.0:
        dx, dy = 0.0, s
    else:
        dx, dy = (1.0 - math.cos(kappa * s)) / kappa, math.sin(kappa * s) / kappa
    return BASE_MM[0] + dx, BASE_MM[1] + dy, BASE_MM[2]


def _fmt(v: float) -> str:
    return f"{v:.6f}"


def write(
    path: Path,
    *,
    version: str,
    unit: str,
    scale: float,
    take: str,
    parent_row: bool,
    timecode: bool,
    rigid_body: bool,
    unlabeled: bool,
    first_frame: int,
) -> None:
    meta = [
        ("Format Version", version),
        ("Take Name", take),
        ("Take Notes", "SYNTHETIC test data written by softshape (not a recording)"),
        ("Capture Frame Rate", f"{RATE_HZ:.6f}"),
        ("Export Frame Rate", f"{RATE_HZ:.6f}"),
        ("Capture Start Time", "2024-05-14 03.12.45.120 PM"),
        ("Capture Start Frame", str(first_frame)),
        ("Total Frames in Take", str(N_FRAMES)),
        ("Total Exported Frames", str(N_FRAMES)),
        ("Rotation Type", "Quaternion"),
        ("Length Units", unit),
        ("Coordinate Space", "Global"),
    ]
    cols: list[tuple[str, str, str, str, str, str]] = []  # type, name, id, parent, comp, axis
    if rigid_body:
        for ax in "XYZW":
            cols.append(("Rigid Body", "Base", "1", "", "Rotation", ax))
        for ax in "XYZ":
            cols.append(("Rigid Body", "Base", "1", "", "Position", ax))
        cols.append(("Rigid Body", "Base", "1", "", "Mean Marker Error", ""))
    for m in range(len(ARC_S_MM)):
        ident = f"{0x8908D55B + 2 * m:08X}8B1A11EAF43947E3DD4CBA4"
        for ax in "XYZ":
            cols.append(("Marker", f"Finger:M{m + 1}", ident, "Finger", "Position", ax))
    if unlabeled:
        for ax in "XYZ":
            cols.append(("Marker", "Unlabeled 1021", "9F:D842698FB0A611F0", "", "Position", ax))

    lead = 3 if timecode else 2
    pad = [""] * (lead - 2)
    lines = [",".join(f"{k},{v}" for k, v in meta), ""]
    lines.append(",".join(["", "Type", *pad] + [c[0] for c in cols]))
    lines.append(",".join(["", "Name", *pad] + [c[1] for c in cols]))
    lines.append(",".join(["", "ID", *pad] + [f'"{c[2]}"' for c in cols]))
    if parent_row:
        lines.append(",".join(["", "Parent", *pad] + [c[3] for c in cols]))
    lines.append(",".join(["", "", *pad] + [c[4] for c in cols]))
    axis = ["Frame", "Time (Seconds)"] + (["TimeCode"] if timecode else [])
    lines.append(",".join(axis + [c[5] for c in cols]))
    for k in range(N_FRAMES):
        t = (first_frame + k) / RATE_HZ
        row = [str(first_frame + k), _fmt(t)]
        if timecode:
            row.append(f"15:26:46:{k:02d}.00")
        if rigid_body:
            row += ["0.000000", "0.000000", "0.000000", "1.000000"]
            row += [_fmt(v * scale) for v in BASE_MM] + ["0.000120"]
        for m in range(len(ARC_S_MM)):
            if (k, m) in OCCLUDED:
                row += ["", "", ""]
            else:
                row += [_fmt(v * scale) for v in marker_mm(k, m)]
        if unlabeled:
            row += ["", "", ""] if k % 2 else [_fmt(v * scale) for v in (300.0, 10.0, 5.0)]
        lines.append(",".join(row))
    path.write_text("\r\n".join(lines) + "\r\n", encoding="utf-8", newline="")


def main() -> None:
    write(
        HERE / "finger_mm_v123.csv",
        version="1.23",
        unit="Millimeters",
        scale=1.0,
        take="finger_mm",
        parent_row=False,
        timecode=False,
        rigid_body=False,
        unlabeled=False,
        first_frame=0,
    )
    write(
        HERE / "finger_m_v125.csv",
        version="1.25",
        unit="Meters",
        scale=0.001,
        take="finger_m",
        parent_row=True,
        timecode=False,
        rigid_body=True,
        unlabeled=True,
        first_frame=0,
    )
    write(
        HERE / "finger_cm_v124_timecode.csv",
        version="1.24",
        unit="Centimeters",
        scale=0.1,
        take="finger_cm",
        parent_row=False,
        timecode=True,
        rigid_body=False,
        unlabeled=True,
        first_frame=1000,
    )


if __name__ == "__main__":
    main()
