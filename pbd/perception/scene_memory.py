"""Scene-layout memory: the last known world pose of every object instance.

The paper's robot targets objects that are out of view by moving to their last
known pose and re-perceiving them (object permanence). This module keeps that
knowledge and decides what to believe:

* a new instance is believed at once (``appeared``);
* an observation within ``jump_threshold_m`` / ``jump_threshold_rad`` of the
  current estimate replaces it (one good detection is better than an average
  with an older pose the object may have left);
* a larger jump is an outlier until ``confirmations`` consecutive observations
  agree with each other at the new place; then it is believed (``moved``);
* a held object moves rigidly with the TCP, and observations never tear it away;
* an instance expected in view but not detected loses confidence; below
  ``lost_confidence`` it is ``lost`` — and still queryable, with its last pose and
  age, until seen again. Being out of view is no evidence against a pose, so age
  alone makes an instance lost only if ``lost_after_s`` is set (default: never).

Poses are 4x4 ``world_T_object`` matrices, times are the caller's clock (s).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from pbd.geometry import Matrix, rotation_angle

log = logging.getLogger(__name__)

EventKind = Literal["appeared", "moved", "lost"]


@dataclass(frozen=True)
class ObjectObservation:
    """One detection of one object instance, already in the WORLD frame."""

    instance_id: str
    object_type: str
    pose: np.ndarray
    stamp: float
    tag_ids: tuple[int, ...] = ()
    reprojection_error_px: float = 0.0


@dataclass(frozen=True)
class ObjectEstimate:
    """What the memory believes about one instance (a snapshot; never mutated).

    ``last_seen`` is the time of the last accepted observation; ``pose_stamp`` the
    time the pose was last established (observed, carried with the TCP or placed).
    """

    instance_id: str
    object_type: str
    pose: np.ndarray
    confidence: float
    last_seen: float
    seen_count: int
    held: bool
    lost: bool = False
    pose_stamp: float = math.nan
    tag_ids: tuple[int, ...] = ()
    in_hand: np.ndarray | None = None
    """tcp_T_object while held: where the grasp put it in the hand."""

    def age(self, now: float) -> float:
        """Seconds since the instance was last seen."""
        return now - self.last_seen

    def tcp_T_object(self, world_T_tcp: np.ndarray) -> np.ndarray:
        """Where the object is relative to the TCP at ``world_T_tcp``: a held one where the
        grasp put it in the hand (its world pose was carried with the TCP of the last
        update, which an arm still moving has left since), else from the two poses."""
        if self.in_hand is not None:
            return self.in_hand
        return np.linalg.inv(world_T_tcp) @ self.pose


@dataclass(frozen=True)
class SceneEvent:
    """A change of belief worth telling the engine and the user about."""

    kind: EventKind
    instance_id: str
    object_type: str
    pose: np.ndarray
    stamp: float


@dataclass
class _Track:
    estimate: ObjectEstimate
    pending: list[ObjectObservation] = field(default_factory=list)
    tcp_T_object: Matrix | None = None
    event_pose: Matrix | None = None


class SceneMemory:
    """Object instances with world pose, confidence, last-seen time and count."""

    def __init__(
        self,
        *,
        jump_threshold_m: float = 0.02,
        jump_threshold_rad: float = 0.1,
        confirmations: int = 2,
        lost_after_s: float = math.inf,
        lost_confidence: float = 0.2,
        seen_gain: float = 0.5,
        miss_decay: float = 0.5,
        move_event_m: float = 0.005,
        move_event_rad: float = 0.05,
        on_event: Callable[[SceneEvent], None] | None = None,
    ) -> None:
        if confirmations < 1:
            raise ValueError("confirmations must be >= 1")
        self.jump_threshold_m = jump_threshold_m
        self.jump_threshold_rad = jump_threshold_rad
        self.confirmations = confirmations
        self.lost_after_s = lost_after_s
        self.lost_confidence = lost_confidence
        self.seen_gain = seen_gain
        self.miss_decay = miss_decay
        self.move_event_m = move_event_m
        self.move_event_rad = move_event_rad
        self._on_event = on_event
        self._tracks: dict[str, _Track] = {}

    # ------------------------------------------------------------------ queries
    def get(self, instance_id: str) -> ObjectEstimate | None:
        """Last known estimate of an instance (object permanence), or None if never seen."""
        track = self._tracks.get(instance_id)
        return None if track is None else track.estimate

    def instances(self, object_type: str | None = None) -> list[ObjectEstimate]:
        """All known instances (optionally of one type), sorted by instance id."""
        return [
            t.estimate
            for _, t in sorted(self._tracks.items())
            if object_type is None or t.estimate.object_type == object_type
        ]

    # ------------------------------------------------------------------ updates
    def update(self, observations: Sequence[ObjectObservation], now: float) -> None:
        """Fold one perception cycle's observations in, then age out the unseen."""
        for obs in observations:
            self._observe(obs)
        self._expire(now)

    def mark_not_seen(self, visible_instance_ids_expected: Iterable[str], now: float) -> None:
        """Lower confidence of instances that should have been in view but were not detected."""
        for instance_id in visible_instance_ids_expected:
            track = self._tracks.get(instance_id)
            if track is None or track.estimate.held:
                continue
            est = track.estimate
            track.pending.clear()
            track.estimate = replace(est, confidence=est.confidence * self.miss_decay)
            if track.estimate.confidence < self.lost_confidence:
                self._mark_lost(track, now)
        self._expire(now)

    def attach(self, instance_id: str, tcp_T_object: np.ndarray) -> None:
        """The gripper holds the instance: from now on it moves with the TCP."""
        track = self._require(instance_id)
        track.tcp_T_object = np.array(tcp_T_object, dtype=float)
        track.pending.clear()
        track.estimate = replace(
            track.estimate, held=True, lost=False, in_hand=track.tcp_T_object.copy()
        )

    def detach(self, instance_id: str, world_T_object: np.ndarray, now: float) -> None:
        """The gripper released the instance at ``world_T_object`` (e.g. after a place)."""
        track = self._require(instance_id)
        track.tcp_T_object = None
        track.estimate = replace(
            track.estimate,
            pose=np.array(world_T_object, dtype=float),
            held=False,
            pose_stamp=now,
            in_hand=None,
        )
        self._maybe_moved(track, now)

    def update_held(self, world_T_tcp: np.ndarray, now: float) -> None:
        """Carry every held instance along with the TCP pose."""
        for track in self._tracks.values():
            if track.tcp_T_object is not None:
                pose = np.asarray(world_T_tcp, dtype=float) @ track.tcp_T_object
                track.estimate = replace(track.estimate, pose=pose, pose_stamp=now)

    def forget(self, instance_id: str) -> None:
        """Drop an instance entirely (e.g. it left the cell)."""
        self._tracks.pop(instance_id, None)

    # ------------------------------------------------------------------ internals
    def _require(self, instance_id: str) -> _Track:
        track = self._tracks.get(instance_id)
        if track is None:
            raise KeyError(f"unknown object instance {instance_id!r}")
        return track

    def _close(self, a: Matrix, b: Matrix) -> bool:
        dist = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
        return dist <= self.jump_threshold_m and (
            rotation_angle(a[:3, :3], b[:3, :3]) <= self.jump_threshold_rad
        )

    def _observe(self, obs: ObjectObservation) -> None:
        pose = np.array(obs.pose, dtype=float)
        track = self._tracks.get(obs.instance_id)
        if track is None:
            est = ObjectEstimate(
                instance_id=obs.instance_id,
                object_type=obs.object_type,
                pose=pose,
                confidence=self.seen_gain,
                last_seen=obs.stamp,
                seen_count=1,
                held=False,
                pose_stamp=obs.stamp,
                tag_ids=obs.tag_ids,
            )
            track = _Track(estimate=est, event_pose=pose)
            self._tracks[obs.instance_id] = track
            self._emit("appeared", est, obs.stamp)
            return
        est = track.estimate
        if est.held:
            track.estimate = replace(est, last_seen=obs.stamp, seen_count=est.seen_count + 1)
            return
        if not self._close(pose, est.pose) and not est.lost:
            if track.pending and not self._close(pose, track.pending[-1].pose):
                track.pending.clear()
            track.pending.append(obs)
            if len(track.pending) < self.confirmations:
                log.debug(
                    "%s: jump not believed yet (%d/%d)",
                    obs.instance_id,
                    len(track.pending),
                    self.confirmations,
                )
                return
        track.pending.clear()
        was_lost = est.lost
        confidence = est.confidence + (1.0 - est.confidence) * self.seen_gain
        track.estimate = replace(
            est,
            pose=pose,
            confidence=confidence,
            last_seen=obs.stamp,
            seen_count=est.seen_count + 1,
            lost=False,
            pose_stamp=obs.stamp,
            tag_ids=obs.tag_ids,
        )
        if was_lost:
            track.event_pose = pose
            self._emit("appeared", track.estimate, obs.stamp)
        else:
            self._maybe_moved(track, obs.stamp)

    def _maybe_moved(self, track: _Track, now: float) -> None:
        pose = track.estimate.pose
        ref = track.event_pose
        if ref is not None:
            dist = float(np.linalg.norm(pose[:3, 3] - ref[:3, 3]))
            angle = rotation_angle(pose[:3, :3], ref[:3, :3])
            if dist < self.move_event_m and angle < self.move_event_rad:
                return
        track.event_pose = pose
        self._emit("moved", track.estimate, now)

    def _expire(self, now: float) -> None:
        for track in self._tracks.values():
            est = track.estimate
            if not est.held and not est.lost and now - est.last_seen > self.lost_after_s:
                self._mark_lost(track, now)

    def _mark_lost(self, track: _Track, now: float) -> None:
        if track.estimate.lost:
            return
        track.estimate = replace(track.estimate, lost=True)
        self._emit("lost", track.estimate, now)

    def _emit(self, kind: EventKind, est: ObjectEstimate, now: float) -> None:
        log.info("%s %s at t=%.3f", est.instance_id, kind, now)
        if self._on_event is not None:
            self._on_event(SceneEvent(kind, est.instance_id, est.object_type, est.pose, now))


def nearest(
    estimates: Iterable[ObjectEstimate], point: np.ndarray, *, planar: bool = False
) -> ObjectEstimate | None:
    """The estimate closest to a world point (in x/y only when ``planar``), or None."""
    n = 2 if planar else 3
    return min(
        estimates,
        key=lambda e: float(np.linalg.norm(e.pose[:n, 3] - np.asarray(point)[:n])),
        default=None,
    )
