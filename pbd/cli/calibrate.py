"""``pbd calibrate``: camera intrinsics from images of a printed AprilGrid, and its print.

``pbd calibrate board board.pdf`` prints the board at true scale; ``pbd calibrate camera
IMAGES... --out camera.yaml`` solves intrinsics and distortion from photographs of it,
checks the reprojection error and the image coverage, and writes the ROS/OpenCV YAML
that ``--calibration`` and ``load_camera`` read. The board options must match between
the two (they are printed on the board).
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated

import cv2
import typer

from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage, warm_perception
from pbd.cli.output import check_output, write_output
from pbd.perception.board import AprilGrid
from pbd.perception.calibration import (
    MODELS,
    CalibrationFailed,
    calibrate,
    calibration_yaml,
    find_board,
)

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm"}

calibrate_app = typer.Typer(
    help="Calibrate the camera from images of a printed tag board (and print the board).",
    no_args_is_help=True,
)

Rows = Annotated[int, typer.Option("--rows", help="tags per column of the board")]
Cols = Annotated[int, typer.Option("--cols", help="tags per row of the board")]
TagSize = Annotated[float, typer.Option("--tag-size", help="black square of one tag (m)")]
Spacing = Annotated[float, typer.Option("--spacing", help="gap between tags / tag size")]
Family = Annotated[str, typer.Option("--family", help="tag family")]
FirstId = Annotated[int, typer.Option("--first-id", help="id of the bottom-left tag")]


def _board(
    rows: int, cols: int, tag_size: float, spacing: float, family: str, first_id: int
) -> AprilGrid:
    try:
        return AprilGrid(rows, cols, tag_size, spacing, family, first_id)
    except ValueError as exc:
        fail_usage(f"board: {exc}")


@calibrate_app.command("board")
def board_command(
    out: Annotated[Path, typer.Argument(help="board.pdf (vector) or board.png")],
    dpi: Annotated[float, typer.Option("--dpi", help="PNG resolution")] = 300.0,
    rows: Rows = 6,
    cols: Cols = 6,
    tag_size: TagSize = 0.024,
    spacing: Spacing = 0.3,
    family: Family = "tag36h11",
    first_id: FirstId = 0,
) -> None:
    """Write the AprilGrid at true scale (print it at 100 %, then check the 50 mm bar)."""
    grid = _board(rows, cols, tag_size, spacing, family, first_id)
    suffix = out.suffix.lower()
    if suffix not in (".pdf", ".png"):
        fail_usage(f"{out}: the board is written as .pdf or .png, not {out.suffix or 'no suffix'}")
    check_output(out, "board")
    if suffix == ".png" and dpi < 72.0:
        fail_usage(f"--dpi must be at least 72, got {dpi:g}")
    data = grid.to_pdf() if suffix == ".pdf" else grid.to_png(dpi)
    write_output(out, data, "the board")
    w, h = grid.page_m()
    typer.echo(f"{out}: {grid.describe()}, page {w * 1e3:.0f} x {h * 1e3:.0f} mm")
    raise typer.Exit(EXIT_OK)


def _images(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            files += sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        elif p.is_file():
            files.append(p)
        else:
            fail_usage(f"{p}: no such file or directory")
    if not files:
        fail_usage("no images given (files, or folders of .png/.jpg/... files)")
    return files


@calibrate_app.command("camera")
def camera_command(
    images: Annotated[list[Path], typer.Argument(help="images of the board, or folders of them")],
    out: Annotated[Path, typer.Option("--out", help="calibration YAML to write")],
    rows: Rows = 6,
    cols: Cols = 6,
    tag_size: TagSize = 0.024,
    spacing: Spacing = 0.3,
    family: Family = "tag36h11",
    first_id: FirstId = 0,
    model: Annotated[
        str, typer.Option("--model", help="plumb_bob or rational_polynomial")
    ] = "plumb_bob",
    grid: Annotated[int, typer.Option("--grid", help="coverage mesh (N x N image regions)")] = 4,
    min_coverage: Annotated[
        float, typer.Option("--min-coverage", help="share of the mesh that must hold corners")
    ] = 0.8,
    max_rms: Annotated[
        float, typer.Option("--max-rms", help="largest RMS error accepted (px)")
    ] = 1.0,
    force: Annotated[bool, typer.Option("--force", help="write even if the checks fail")] = False,
    camera_name: Annotated[str, typer.Option("--camera-name", help="name in the YAML")] = "camera",
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Intrinsics and distortion from images of the board, checked, written as YAML."""
    board = _board(rows, cols, tag_size, spacing, family, first_id)
    if model not in MODELS:
        fail_usage(f"--model must be one of {', '.join(sorted(MODELS))}, got {model!r}")
    if not 2 <= grid <= 16:
        fail_usage(f"--grid must be 2..16, got {grid}")
    check_output(out, "--out")
    files = _images(images)
    warm_perception()
    views, size = [], None
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if img is None:
            fail_usage(f"{f}: not an image OpenCV can read")
        shape = (img.shape[1], img.shape[0])
        if size is not None and shape != size:
            fail_usage(
                f"{f} is {shape[0]}x{shape[1]} but {files[0]} is {size[0]}x{size[1]}: "
                "calibrate one camera mode at a time"
            )
        size = shape
        views.append(find_board(img, board, str(f)))
    assert size is not None
    try:
        cal = calibrate(views, size, board, distortion_model=model, grid=grid)
    except CalibrationFailed as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    problems = cal.problems(min_coverage=min_coverage, max_rms_px=max_rms)
    written = not problems or force
    if written:
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        provenance = f"from {len(files)} image(s), {stamp}"
        write_output(out, calibration_yaml(cal, camera_name, provenance), "the calibration")
    if as_json:
        typer.echo(
            json.dumps(
                {**cal.to_dict(), "problems": problems, "written": str(out) if written else None},
                indent=2,
            )
        )
    else:
        _report(cal, problems, written)
    raise typer.Exit(EXIT_OK if not problems or force else EXIT_INVALID)


def _report(cal, problems: list[str], written: bool) -> None:
    c = cal.camera
    typer.echo(f"{len(cal.views_used)} view(s) used, {len(cal.views_skipped)} skipped")
    for name, why in cal.views_skipped.items():
        typer.echo(f"  skipped {name}: {why}")
    typer.echo(f"fx {c.fx:.2f}  fy {c.fy:.2f}  cx {c.cx:.2f}  cy {c.cy:.2f} px")
    typer.echo(
        f"distortion ({cal.distortion_model}): " + ", ".join(f"{v:+.5f}" for v in c.distortion)
    )
    worst = max(cal.per_view_rms_px.items(), key=lambda kv: kv[1])
    typer.echo(
        f"reprojection error {cal.rms_px:.3f} px RMS (worst view {worst[0]}: {worst[1]:.3f} px)"
    )
    cov = cal.coverage
    typer.echo(
        f"coverage {cov.cells_covered}/{cov.grid * cov.grid} image regions, board tilted "
        f"up to {cov.max_tilt_deg:.0f} deg"
    )
    for p in problems:
        typer.echo(f"problem: {p}", err=True)
    if not written:
        typer.echo("nothing written (use --force to write anyway)", err=True)


def register(app: typer.Typer) -> None:
    """Add ``pbd calibrate ...`` to the app."""
    app.add_typer(calibrate_app, name="calibrate")
