"""The frame editor in the browser: pick a taught frame, drag it, see the verdict, save.

The gizmo (``/editor``) sits on the chosen frame at the reference instance's
current pose (the object for a grasp frame, the target for a place frame).
Every drag converts the gizmo's world pose into that reference frame and
re-runs the compiler's checks; the diagnostics appear under the gizmo's
controls. Save writes the file only when it stays valid
(:meth:`FrameEditor.save`). With a :class:`pbd.view.access.ViewerAccess`
that requires pairing, an unpaired browser's frame choice, drag and save are
refused (the dropdown and the gizmo snap back).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import viser

from pbd import geometry
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.view.access import ViewerAccess
from pbd.view.frame_editor import FrameEditor, FrameIssue, FrameRef, SaveResult
from pbd.view.poses import from_viser, to_viser

log = logging.getLogger(__name__)

EDITOR_GIZMO = "/editor"

Locate = Callable[[str], Matrix | None]
"""World pose of the first known instance of an object type, or None."""


def issues_markdown(issues: list[FrameIssue]) -> str:
    if not issues:
        return "✅ frame obeys every grasp/place rule"
    return "\n\n".join(f"❌ **{i.severity}** `{i.code}`: {i.message}" for i in issues)


class FrameEditorPanel:
    """GUI and gizmo around a :class:`FrameEditor`."""

    def __init__(
        self,
        server: viser.ViserServer,
        editor: FrameEditor,
        locate: Locate,
        on_saved: Callable[[str, ObjectType], None] | None = None,
        access: ViewerAccess | None = None,
    ) -> None:
        self.server = server
        self.access = access or ViewerAccess(None)
        self.editor = editor
        self.locate = locate
        self.on_saved = on_saved
        self.ref: FrameRef | None = None
        self.issues: list[FrameIssue] = []
        self.last_save: SaveResult | None = None
        self._world_T_ref = geometry.transform()
        self._refs = {ref.label: ref for ref in editor.frames()}
        self.gizmo: viser.TransformControlsHandle | None = None
        self._gizmo_pose: tuple = ()
        """The gizmo's last accepted (wxyz, position), restored after a refused drag."""
        with server.gui.add_folder("Frame editor"):
            options = ["(none)", *self._refs]
            self.dropdown = server.gui.add_dropdown(
                "Frame", options=options, initial_value="(none)"
            )
            self.dropdown.on_update(self._on_select)
            self.verdict = server.gui.add_markdown("pick a taught frame to edit")
            self.save_button = server.gui.add_button("Save frame", disabled=True)
            self.save_button.on_click(self._on_save)

    def refresh_frames(self) -> None:
        """Re-list the editable frames (after the editor's object types changed)."""
        self._refs = {ref.label: ref for ref in self.editor.frames()}
        self.dropdown.options = ["(none)", *self._refs]

    # -- actions --------------------------------------------------------------------
    def select(self, label: str) -> None:
        """Edit the frame with this label (as in the dropdown); ``(none)`` closes."""
        self.dropdown.value = label
        self._open(self._refs.get(label))

    def pose_in_reference(self) -> Matrix:
        """The gizmo's pose in the frame's reference frame (object or target)."""
        if self.gizmo is None:
            raise RuntimeError("no frame is being edited")
        world = from_viser(self.gizmo.wxyz, self.gizmo.position)
        return geometry.invert(self._world_T_ref) @ world

    def save(self) -> SaveResult | None:
        """Save the edited frame (only if its file stays valid); returns what happened."""
        if self.ref is None:
            return None
        ref = self.ref
        result = self.editor.save(ref, self.pose_in_reference())
        self.last_save = result
        if result.saved:
            self.verdict.content = f"saved into `{result.path.name}`\n\n" + issues_markdown(
                result.issues
            )
            if self.on_saved is not None:
                self.on_saved(ref.object_type, self.editor.objects[ref.object_type].type)
            log.info("saved %s into %s", ref.label, result.path)
        else:
            errors = [d.format_text() for r in result.reports for d in r.diagnostics
                      if d.severity == "error"]  # fmt: skip
            self.verdict.content = "**not saved**\n\n" + (
                "\n\n".join(errors) if errors else issues_markdown(result.issues)
            )
        return result

    # -- internals ------------------------------------------------------------------
    def _on_save(self, event: viser.GuiEvent) -> None:
        if not self.access.allows(event.client_id):
            self.access.refuse(event.client_id, "saving a frame")
            return
        self.save()

    def _on_select(self, event: viser.GuiEvent) -> None:
        if event.client_id is None:  # select() opens its own
            return
        if not self.access.allows(event.client_id):
            self.dropdown.value = self.ref.label if self.ref is not None else "(none)"
            self.access.refuse(event.client_id, "choosing a frame to edit")
            return
        self._open(self._refs.get(self.dropdown.value))

    def _open(self, ref: FrameRef | None) -> None:
        if self.gizmo is not None:
            self.gizmo.remove()
            self.gizmo = None
        self.ref = ref
        if ref is None:
            self.save_button.disabled = True
            self.verdict.content = "pick a taught frame to edit"
            return
        world_T_ref = self.locate(ref.reference_type)
        if world_T_ref is None:
            self.ref = None
            self.verdict.content = f"no instance of {ref.reference_type!r} is known yet"
            return
        self._world_T_ref = world_T_ref
        wxyz, position = to_viser(world_T_ref @ self.editor.current(ref))
        self.gizmo = self.server.scene.add_transform_controls(
            EDITOR_GIZMO, scale=0.08, wxyz=wxyz, position=position
        )
        self._gizmo_pose = (wxyz, position)
        self.gizmo.on_update(self._on_drag)
        self.save_button.disabled = False
        self._recheck()

    async def _on_drag(self, event: viser.TransformControlsEvent) -> None:
        gizmo = event.target
        if not self.access.allows(event.client_id):
            gizmo.wxyz, gizmo.position = self._gizmo_pose
            self.access.refuse(event.client_id, "dragging a taught frame")
            return
        self._gizmo_pose = (gizmo.wxyz, gizmo.position)
        self._recheck()

    def _recheck(self) -> None:
        if self.ref is None:
            return
        self.issues = self.editor.check(self.ref, self.pose_in_reference())
        self.verdict.content = issues_markdown(self.issues)
