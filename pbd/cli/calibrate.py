"""``pbd calibrate``: the camera's intrinsics and its mount from a printed AprilGrid.

``pbd calibrate board board.pdf`` prints the board at true scale; ``pbd calibrate camera
IMAGES... --out camera.yaml`` solves intrinsics and distortion from photographs of it,
checks the reprojection error and the image coverage, and writes the ROS/OpenCV YAML
that ``--calibration`` and ``load_camera`` read. ``pbd calibrate hand-eye --cell CELL``
drives the arm through views of the board lying still (or reads recorded pairs), solves
AX = XB and writes the camera mount into the cell file. The board options must match
the board (they are printed on it).
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
import typer

from pbd.bt.engine import load_cell
from pbd.cell.cell_file import cell_configurations
from pbd.cell.errors import CellError
from pbd.cell.handeye import capture_views
from pbd.cell.registry import open_cell
from pbd.cli.common import EXIT_INVALID, EXIT_OK, fail_usage, print_invalid, warm_kernels
from pbd.cli.output import check_output, write_output
from pbd.dsl.cell import MountCalibration
from pbd.dsl.edit import EditRejected, write_camera_intrinsics, write_camera_mount
from pbd.dsl.validate import InvalidFiles
from pbd.files import did_you_mean
from pbd.geometry import matrix_to_quat, rotation_angle
from pbd.perception.board import AprilGrid
from pbd.perception.boards import BoardView, CharucoBoard, Chessboard, print_png
from pbd.perception.calibration import (
    MODELS,
    Board,
    CalibrationFailed,
    Progress,
    calibrate,
    calibration_yaml,
    collect_views,
    find_board,
)
from pbd.perception.camera import CameraModel
from pbd.perception.handeye import HandEyeFailed, solve_hand_eye
from pbd.perception.handeye_pairs import PairsError, load_views, pair_from_view, save_views
from pbd.perception.sources import EndOfStream, SourceError, open_source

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


BOARDS = ("aprilgrid", "chessboard", "charuco")
Kind = Annotated[str, typer.Option("--board", help="aprilgrid (pbd's own), chessboard or charuco")]
SquaresX = Annotated[
    int | None, typer.Option("--squares-x", help="chessboard/ChArUco: squares along a row")
]
SquaresY = Annotated[
    int | None, typer.Option("--squares-y", help="chessboard/ChArUco: squares down a column")
]
SquareSize = Annotated[
    float | None, typer.Option("--square-size", help="chessboard/ChArUco: one square (m)")
]
MarkerSize = Annotated[
    float | None, typer.Option("--marker-size", help="ChArUco: one marker's black square (m)")
]
Dictionary = Annotated[
    str, typer.Option("--dictionary", help="ChArUco: the markers' dictionary, as OpenCV names it")
]
Legacy = Annotated[bool, typer.Option("--legacy", help="ChArUco: OpenCV's layout before 4.6")]


def _board(
    rows: int, cols: int, tag_size: float, spacing: float, family: str, first_id: int
) -> AprilGrid:
    try:
        return AprilGrid(rows, cols, tag_size, spacing, family, first_id)
    except ValueError as exc:
        fail_usage(f"board: {exc}")


def _any_board(
    kind: str,
    grid: tuple[int, int, float, float, str, int],
    squares_x: int | None,
    squares_y: int | None,
    square_size: float | None,
    marker_size: float | None,
    dictionary: str,
    legacy: bool,
) -> Board:
    """The board the options describe (a chessboard's and ChArUco's sizes default to the
    dataclasses' own, which the report names)."""
    if kind not in BOARDS:
        fail_usage(f"--board must be one of {', '.join(BOARDS)}, got {kind!r}")
    if kind == "aprilgrid":
        return _board(*grid)
    given = {
        k: v
        for k, v in (
            ("squares_x", squares_x),
            ("squares_y", squares_y),
            ("square_m", square_size),
        )
        if v is not None
    }
    try:
        if kind == "chessboard":
            if marker_size is not None:
                fail_usage("--marker-size is a ChArUco option (a chessboard has no markers)")
            return Chessboard(**given)
        if marker_size is not None:
            given["marker_m"] = marker_size
        return CharucoBoard(**given, dictionary=dictionary, legacy=legacy)
    except ValueError as exc:
        fail_usage(f"board: {exc}")


@calibrate_app.command("board")
def board_command(
    out: Annotated[Path, typer.Argument(help="board.pdf (vector, AprilGrid) or board.png")],
    dpi: Annotated[float, typer.Option("--dpi", help="PNG resolution")] = 300.0,
    kind: Kind = "aprilgrid",
    rows: Rows = 6,
    cols: Cols = 6,
    tag_size: TagSize = 0.024,
    spacing: Spacing = 0.3,
    family: Family = "tag36h11",
    first_id: FirstId = 0,
    squares_x: SquaresX = None,
    squares_y: SquaresY = None,
    square_size: SquareSize = None,
    marker_size: MarkerSize = None,
    dictionary: Dictionary = "DICT_5X5_100",
    legacy: Legacy = False,
) -> None:
    """Write the board at true scale (print it at 100 %; the AprilGrid has a 50 mm bar to
    check, a chessboard or ChArUco board's squares are to be measured)."""
    board = _any_board(
        kind, (rows, cols, tag_size, spacing, family, first_id),
        squares_x, squares_y, square_size, marker_size, dictionary, legacy,
    )  # fmt: skip
    suffix = out.suffix.lower()
    if suffix not in (".pdf", ".png"):
        fail_usage(f"{out}: the board is written as .pdf or .png, not {out.suffix or 'no suffix'}")
    if suffix == ".pdf" and not isinstance(board, AprilGrid):
        name = {"chessboard": "chessboard", "charuco": "ChArUco board"}[kind]
        fail_usage(f"{out}: a {name} is written as .png (only the AprilGrid has a PDF)")
    check_output(out, "board")
    if suffix == ".png" and dpi < 72.0:
        fail_usage(f"--dpi must be at least 72, got {dpi:g}")
    if isinstance(board, AprilGrid):
        data = board.to_pdf() if suffix == ".pdf" else board.to_png(dpi)
        w, h = board.page_m()
    else:
        data = print_png(board, dpi)
        w, h = (board.squares_x + 2) * board.square_m, (board.squares_y + 2) * board.square_m
    write_output(out, data, "the board")
    typer.echo(f"{out}: {board.describe()}, page {w * 1e3:.0f} x {h * 1e3:.0f} mm")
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
    images: Annotated[
        list[Path] | None, typer.Argument(help="images of the board, or folders of them")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="calibration YAML to write")] = None,
    camera: Annotated[
        str | None,
        typer.Option(
            "--camera",
            help="take the views live: a device index or /dev/videoN, or an image folder "
            "or video file to replay",
        ),
    ] = None,
    views_wanted: Annotated[
        int, typer.Option("--views", help="with --camera: views to take (Ctrl-C stops early)")
    ] = 20,
    kind: Kind = "aprilgrid",
    rows: Rows = 6,
    cols: Cols = 6,
    tag_size: TagSize = 0.024,
    spacing: Spacing = 0.3,
    family: Family = "tag36h11",
    first_id: FirstId = 0,
    squares_x: SquaresX = None,
    squares_y: SquaresY = None,
    square_size: SquareSize = None,
    marker_size: MarkerSize = None,
    dictionary: Dictionary = "DICT_5X5_100",
    legacy: Legacy = False,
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
    cell: Annotated[
        Path | None,
        typer.Option("--cell", help="also write the intrinsics into this cell file's camera"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Intrinsics and distortion from images of the board (files, or live from --camera),
    checked, written as ROS camera_info YAML (what --calibration and load_camera read)
    and, with --cell, into the cell file's camera block."""
    board = _any_board(
        kind, (rows, cols, tag_size, spacing, family, first_id),
        squares_x, squares_y, square_size, marker_size, dictionary, legacy,
    )  # fmt: skip
    if out is None:
        fail_usage("--out is required (the calibration YAML to write)")
    if cell is not None and not cell.is_file():
        fail_usage(f"--cell {cell}: no such file{did_you_mean(cell)}")
    if model not in MODELS:
        fail_usage(f"--model must be one of {', '.join(sorted(MODELS))}, got {model!r}")
    if not 2 <= grid <= 16:
        fail_usage(f"--grid must be 2..16, got {grid}")
    if bool(images) == (camera is not None):
        fail_usage("give images of the board or --camera, one of the two")
    if not 3 <= views_wanted <= 200:
        fail_usage(f"--views must be 3..200, got {views_wanted}")
    check_output(out, "--out")
    warm_kernels()
    if camera is not None:
        views, size = _live_views(camera, board, views_wanted, grid)
        provenance = f"from {len(views)} view(s) taken from {camera}"
    else:
        files = _images(images or [])
        views, size = _file_views(files, board)
        provenance = f"from {len(files)} image(s)"
    try:
        if size is None:
            raise CalibrationFailed("the source gave no frame")
        cal = calibrate(views, size, board, distortion_model=model, grid=grid)
    except CalibrationFailed as exc:
        hint = "" if isinstance(board, AprilGrid) else f" (looked for a {board.describe()})"
        typer.echo(f"error: {exc}{hint}", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    problems = cal.problems(min_coverage=min_coverage, max_rms_px=max_rms)
    written = not problems or force
    if written:
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        provenance = f"{provenance}, {stamp}"
        write_output(out, calibration_yaml(cal, camera_name, provenance), "the calibration")
        if cell is not None:
            c = cal.camera
            try:
                write_camera_intrinsics(
                    cell, (c.width, c.height), (c.fx, c.fy), (c.cx, c.cy), list(c.distortion)
                )
            except EditRejected as exc:
                typer.echo(f"error: the intrinsics would make {cell} invalid: {exc}", err=True)
                raise typer.Exit(EXIT_INVALID) from None
            typer.echo(f"wrote the intrinsics into {cell}'s camera", err=True)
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


def _file_views(files: list[Path], board: Board) -> tuple[list[BoardView], tuple[int, int]]:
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
    return views, size


def _live_views(
    url: str, board: Board, wanted: int, grid: int
) -> tuple[list[BoardView], tuple[int, int] | None]:
    """Views taken from a live source, each reported with the coverage and the running
    error as it is taken; Ctrl-C (or the end of a replay) stops with the views so far."""
    try:
        source = open_source(url, Path.cwd())
    except SourceError as exc:
        fail_usage(f"--camera {url}: {exc}")

    def frames():
        while True:
            try:
                yield source.read()[0]
            except EndOfStream:
                return
            except SourceError as exc:
                fail_usage(f"--camera {url}: {exc}")

    def progress(p: Progress) -> None:
        cov = p.coverage
        error = "" if p.rms_px is None else f", {p.rms_px:.3f} px RMS"
        typer.echo(
            f"view {p.views}/{wanted} ({p.view.name}): {len(p.view.object_points)} points, "
            f"coverage {cov.cells_covered}/{cov.grid * cov.grid} regions{error}",
            err=True,
        )

    typer.echo(f"taking views of the {board.describe()} from {url} (Ctrl-C to stop)", err=True)
    taken: list[BoardView] = []
    size: list[tuple[int, int]] = []

    def keep(p: Progress) -> None:
        taken.append(p.view)
        size[:] = [p.image_size]
        progress(p)

    try:
        collect_views(frames(), board, max_views=wanted, grid=grid, on_view=keep)
    except KeyboardInterrupt:
        typer.echo(f"stopped: {len(taken)} view(s) taken", err=True)
    except CalibrationFailed as exc:
        fail_usage(f"--camera {url}: {exc}")
    finally:
        source.close()
    return taken, size[0] if size else None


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


@calibrate_app.command("hand-eye")
def hand_eye_command(
    cell: Annotated[Path, typer.Option("--cell", help="cell file whose camera.mount is solved")],
    pairs: Annotated[
        Path | None, typer.Option("--pairs", help="recorded pairs folder (the arm is not moved)")
    ] = None,
    save_pairs: Annotated[
        Path | None, typer.Option("--save-pairs", help="write the views taken as a pairs folder")
    ] = None,
    views: Annotated[int, typer.Option("--views", help="arm poses to take views from")] = 12,
    seed: Annotated[int, typer.Option("--seed", help="seed of the view planner")] = 0,
    start: Annotated[
        str | None,
        typer.Option("--start", help="cell configuration to look at the board from first"),
    ] = None,
    max_residual: Annotated[
        float, typer.Option("--max-residual", help="largest residual written (mm)")
    ] = 1.0,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="solve, write nothing")] = False,
    rows: Annotated[int | None, typer.Option("--rows", help="tags per column of the board")] = None,
    cols: Annotated[int | None, typer.Option("--cols", help="tags per row of the board")] = None,
    tag_size: Annotated[
        float | None, typer.Option("--tag-size", help="black square of one tag (m)")
    ] = None,
    spacing: Annotated[
        float | None, typer.Option("--spacing", help="gap between tags / tag size")
    ] = None,
    family: Annotated[str | None, typer.Option("--family", help="tag family")] = None,
    first_id: Annotated[
        int | None, typer.Option("--first-id", help="id of the bottom-left tag")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """Solve the in-hand camera's mount from views of a fixed board; write it into CELL.

    The board's layout: the options given, else the sim block's board, else the
    defaults of `pbd calibrate board`. Refuses (exit 1, the file untouched) when the
    views cannot determine the mount or its residual is above --max-residual."""
    if not cell.is_file():
        fail_usage(f"{cell}: no such cell file")
    if pairs is not None and not pairs.is_dir():
        fail_usage(f"{pairs}: no such pairs folder")
    if pairs is not None and save_pairs is not None:
        fail_usage("--save-pairs records views the arm takes; with --pairs there are none")
    if save_pairs is not None and not save_pairs.parent.is_dir():
        fail_usage(f"{save_pairs.parent}: no such directory (for --save-pairs)")
    if not 3 <= views <= 100:
        fail_usage(f"--views must be 3..100, got {views}")
    if not max_residual > 0.0:
        fail_usage(f"--max-residual must be positive, got {max_residual:g}")
    try:
        cell_file, objects, _ = load_cell(cell)
    except InvalidFiles as exc:
        print_invalid(exc)
        raise typer.Exit(EXIT_INVALID) from None
    board = _hand_eye_board(cell_file, rows, cols, tag_size, spacing, family, first_id)
    warm_kernels()

    def progress(message: str) -> None:
        typer.echo(f"hand-eye: {message}", err=True)

    if pairs is not None:
        try:
            recorded = load_views(pairs)
        except PairsError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_INVALID) from None
        source = f"{len(recorded)} recorded views in {pairs}"[:500]
        skipped: dict[str, str] = {}
    else:
        recorded, skipped = _capture(cell_file, objects, cell, board, views, seed, start, progress)
        source = f"{len(recorded)} views taken by the arm ({cell_file.backend} cell)"
        if save_pairs is not None:
            try:
                save_views(save_pairs, recorded)
            except (OSError, PairsError) as exc:
                fail_usage(f"--save-pairs {save_pairs}: {exc}")
            progress(f"views saved in {save_pairs}")
    found = []
    for view in recorded:
        pair = pair_from_view(view, board, _camera_model(cell_file))
        if isinstance(pair, str):
            skipped[view.name] = pair
        else:
            found.append(pair)
    for name, why in skipped.items():
        progress(f"skipped {name}: {why}")
    try:
        result = solve_hand_eye(
            [p.base_T_flange for p in found],
            [p.camera_T_board for p in found],
            board_points=np.vstack([board.object_points(i) for i in board.ids]),
        )
    except HandEyeFailed as exc:
        typer.echo(f"error: {exc}; {cell} is unchanged", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    previous = cell_file.camera.mount.matrix()
    change = (
        float(np.linalg.norm(result.flange_T_camera[:3, 3] - previous[:3, 3])) * 1e3,
        math.degrees(rotation_angle(result.flange_T_camera[:3, :3], previous[:3, :3])),
    )
    refused = result.residual_mm > max_residual
    written = not refused and not dry_run
    if written:
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        calibration = MountCalibration(
            method=result.method,
            pairs=result.pairs,
            residual_mm=round(result.residual_mm, 4),
            translation_spread_mm=round(result.translation_spread_mm, 4),
            rotation_spread_deg=round(result.rotation_spread_deg, 4),
            calibrated_at=stamp,
            source=source,
        )
        try:
            write_camera_mount(cell, result.flange_T_camera, calibration)
        except EditRejected as exc:
            typer.echo(f"error: the new mount would make {cell} invalid: {exc}", err=True)
            raise typer.Exit(EXIT_INVALID) from None
    if as_json:
        report = {
            **result.to_dict(),
            "previous_mount": np.round(previous, 8).tolist(),
            "change_mm": round(change[0], 4),
            "change_deg": round(change[1], 4),
            "skipped": skipped,
            "written": str(cell) if written else None,
        }
        typer.echo(json.dumps(report, indent=2))
    else:
        _hand_eye_report(result, change)
    if refused:
        typer.echo(
            f"error: residual {result.residual_mm:.3f} mm is above {max_residual:g} mm "
            f"(--max-residual); {cell} is unchanged",
            err=True,
        )
        raise typer.Exit(EXIT_INVALID)
    if written and not as_json:
        typer.echo(f"wrote camera.mount of {cell}")
    raise typer.Exit(EXIT_OK)


def _hand_eye_board(cell_file, rows, cols, tag_size, spacing, family, first_id) -> AprilGrid:
    """The board: the options given, else the sim's board, else the printed default."""
    spec = cell_file.sim.board if cell_file.backend == "sim" else None
    given = {"rows": rows, "cols": cols, "tag_size_m": tag_size, "spacing": spacing,
             "family": family, "first_id": first_id}  # fmt: skip
    base = AprilGrid() if spec is None else AprilGrid(
        spec.rows, spec.cols, spec.tag_size, spec.spacing, spec.family, spec.first_id
    )  # fmt: skip
    fields = {k: getattr(base, k) for k in given}
    fields.update({k: v for k, v in given.items() if v is not None})
    try:
        return AprilGrid(**fields)
    except ValueError as exc:
        fail_usage(f"board: {exc}")


def _camera_model(cell_file) -> CameraModel:
    c = cell_file.camera
    return CameraModel(c.width, c.height, c.fx, c.fy, c.cx, c.cy, tuple(c.distortion))


def _capture(cell_file, objects, cell_path, board, views, seed, start, progress):
    """The views the arm takes, and the planned views it could not take."""
    try:
        robot_cell = open_cell(cell_file, objects, cell_path.parent)
    except (ValueError, OSError, RuntimeError) as exc:
        fail_usage(f"{cell_path}: the cell does not open: {exc}")
    try:
        q = None
        if start is not None:
            configs = cell_configurations(cell_file, robot_cell.robot)
            if start not in configs:
                fail_usage(f"--start {start!r}: the cell has configurations {sorted(configs)}")
            q = configs[start]
        capture = capture_views(robot_cell, board, views, seed=seed, start=q, progress=progress)
    except HandEyeFailed as exc:
        typer.echo(f"error: {exc}; {cell_path} is unchanged", err=True)
        raise typer.Exit(EXIT_INVALID) from None
    except CellError as exc:
        fail_usage(f"{cell_path}: {exc}")
    finally:
        robot_cell.close()
    return capture.views, capture.skipped


def _hand_eye_report(result, change: tuple[float, float]) -> None:
    typer.echo(f"{result.pairs} pairs; residual by method (mm, board corners' RMS spread):")
    for name, m in sorted(result.methods.items(), key=lambda kv: kv[1].residual_mm):
        mark = "*" if name == result.method else " "
        typer.echo(
            f" {mark} {name:<11} {m.residual_mm:8.3f}   (board moves {m.translation_spread_mm:.3f}"
            f" mm, {m.rotation_spread_deg:.4f} deg)"
        )
    x = result.flange_T_camera
    qx, qy, qz, qw = matrix_to_quat(x[:3, :3])
    typer.echo(
        f"mount ({result.method}): position {x[0, 3]:+.5f} {x[1, 3]:+.5f} {x[2, 3]:+.5f} m, "
        f"orientation xyzw {qx:+.6f} {qy:+.6f} {qz:+.6f} {qw:+.6f}"
    )
    typer.echo(f"change from the file's mount: {change[0]:.2f} mm, {change[1]:.3f} deg")


def register(app: typer.Typer) -> None:
    """Add ``pbd calibrate ...`` to the app."""
    app.add_typer(calibrate_app, name="calibrate")
