"""RGB-D visual odometry for the hand-eye RealSense (colour aligned to depth): V_vo and its variance for W_n.

Keyframe-to-frame, so a 150-frame move drifts only when the keyframe changes: corners of the keyframe
are back-projected with its depth, tracked into each frame by pyramidal Lucas-Kanade (sub-pixel,
started from the predicted reprojection), and the pose comes from solvePnPRansac + Levenberg-Marquardt.
ORB matching against the keyframe re-acquires the track when the prediction fails. Pure numpy + cv2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics


@dataclass(frozen=True)
class OdometryResult:
    """Camera→world pose of the current frame; world = the first frame's camera unless an initial pose was given.

    var_mm2 is the trace of cov_mm2, the 3x3 covariance of position_mm (see RGBDOdometry.track).
    """

    rotation: np.ndarray
    position_mm: np.ndarray
    var_mm2: float
    n_inliers: int
    ok: bool
    cov_mm2: np.ndarray = field(default_factory=lambda: np.full((3, 3), np.nan))
    rms_px: float = float("nan")
    keyframe: bool = False

    @property
    def matrix(self) -> np.ndarray:
        """4x4 homogeneous camera→world transform (mm)."""
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self.rotation, self.position_mm
        return m

    def camera_pose(self) -> CameraPose:
        return CameraPose(self.rotation, self.position_mm)


@dataclass
class _Keyframe:
    grey: np.ndarray
    pts_px: np.ndarray  # (n, 2) float32 corner positions
    obj_mm: np.ndarray  # (n, 3) float64 camera-frame points of those corners
    rotation: np.ndarray  # keyframe camera -> world
    position_mm: np.ndarray
    cov_mm2: np.ndarray
    orb_idx: np.ndarray | None = None  # rows of pts_px/obj_mm that have ORB descriptors
    orb_desc: np.ndarray | None = None


class RGBDOdometry:
    """Track a hand-eye RGB-D stream; one `track(image, depth)` call per frame, in order.

    Parameters: max_features corners per keyframe; min_inliers below which a frame fails;
    a new keyframe is taken when the inliers fall under keyframe_ratio of the keyframe's corners or
    the median image shift exceeds keyframe_shift_px; ransac_px is the PnP inlier threshold;
    sigma_floor_px the least pixel noise assumed in the variance; failed_var_mm2 the variance of a
    failed frame; after lost_after failed frames in a row the next trackable frame becomes a keyframe
    at the last good pose, with lost_var_mm2 added to its variance (its offset is unknown).
    """

    def __init__(self, intrinsics: Intrinsics, *, initial_pose: CameraPose | None = None,
                 max_features: int = 500, min_inliers: int = 25, keyframe_ratio: float = 0.6,
                 keyframe_shift_px: float = 60.0, ransac_px: float = 1.0, sigma_floor_px: float = 0.05,
                 failed_var_mm2: float = 1e6, lost_after: int = 5, lost_var_mm2: float = 100.0,
                 min_depth_mm: float = 100.0, max_depth_mm: float = 3000.0, lk_window_px: int = 21) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise InputError(f"odometry: intrinsics must be a suregrip.geometry.Intrinsics, "
                             f"got {type(intrinsics).__name__}")
        if min_inliers < 6:
            raise InputError(f"odometry: min_inliers must be at least 6 (PnP needs them), got {min_inliers}")
        self.intr = intrinsics
        self.K = np.array([[intrinsics.fx, 0, intrinsics.ppx], [0, intrinsics.fy, intrinsics.ppy], [0, 0, 1]], float)
        self.initial_pose = initial_pose or CameraPose(np.eye(3), np.zeros(3))
        self.max_features, self.min_inliers = int(max_features), int(min_inliers)
        self.keyframe_ratio, self.keyframe_shift_px = float(keyframe_ratio), float(keyframe_shift_px)
        self.ransac_px, self.sigma_floor_px = float(ransac_px), float(sigma_floor_px)
        self.failed_var_mm2, self.lost_after, self.lost_var_mm2 = float(failed_var_mm2), int(lost_after), float(
            lost_var_mm2)
        self.min_depth_mm, self.max_depth_mm = float(min_depth_mm), float(max_depth_mm)
        self.lk_window_px = int(lk_window_px)
        self._orb = cv2.ORB_create(nfeatures=1000, fastThreshold=10)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
        self.reset()

    def reset(self) -> None:
        """Forget the track: the next frame is the first again."""
        self._kf: _Keyframe | None = None
        self._last: OdometryResult | None = None
        self._rt: tuple[np.ndarray, np.ndarray] | None = None  # keyframe -> current (rvec, tvec), last good
        self._velocity: tuple[np.ndarray, np.ndarray] | None = None
        self._failed = 0
        self.frames = 0
        self.keyframes = 0

    # ---------------------------------------------------------------- inputs
    def _inputs(self, image: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        img, dep = np.asarray(image), np.asarray(depth)
        h, w = self.intr.height, self.intr.width
        if img.dtype != np.uint8:
            raise InputError(f"odometry: image has dtype {img.dtype}; give 8-bit grey (HxW) or BGR (HxWx3) uint8")
        if dep.dtype != np.uint16:
            raise InputError(f"odometry: depth has dtype {dep.dtype}; give raw z16 counts as uint16 (HxW)")
        if img.ndim == 3 and img.shape[2] == 3:
            grey = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2GRAY)
        elif img.ndim == 2:
            grey = np.ascontiguousarray(img)
        else:
            raise InputError(f"odometry: image has shape {img.shape}; give grey HxW or BGR HxWx3")
        if grey.shape != (h, w) or dep.shape != (h, w):
            raise InputError(f"odometry: image {img.shape[:2]} and depth {dep.shape} must both be {h}x{w} "
                             "(colour aligned to depth, as the intrinsics say)")
        return grey, dep

    # ---------------------------------------------------------------- keyframes
    def _make_keyframe(self, grey: np.ndarray, depth: np.ndarray, rotation: np.ndarray, position_mm: np.ndarray,
                       cov_mm2: np.ndarray) -> _Keyframe | None:
        """Corners with valid, locally continuous depth, back-projected; None if too few."""
        corners = cv2.goodFeaturesToTrack(grey, self.max_features, 0.01, 8, blockSize=7)
        if corners is None or len(corners) < self.min_inliers:
            return None
        pts = corners.reshape(-1, 2).astype(np.float32)
        z_mm = depth.astype(np.float32) * np.float32(self.intr.depth_scale_mm)
        valid = (z_mm >= self.min_depth_mm) & (z_mm <= self.max_depth_mm)
        k = np.ones((5, 5), np.uint8)
        hi = cv2.dilate(np.where(valid, z_mm, 0).astype(np.float32), k)
        lo = cv2.erode(np.where(valid, z_mm, 1e9).astype(np.float32), k)
        smooth = (hi - lo) < np.maximum(0.02 * z_mm, 3.0)
        # bilinear depth at the sub-pixel corner, where the 5x5 block around it has no depth step
        zi = cv2.remap(z_mm, pts[:, 0].reshape(-1, 1), pts[:, 1].reshape(-1, 1), cv2.INTER_LINEAR).reshape(-1)
        u, v = np.rint(pts[:, 0]).astype(int), np.rint(pts[:, 1]).astype(int)
        inside = (u >= 0) & (u < self.intr.width) & (v >= 0) & (v < self.intr.height)
        u, v = np.clip(u, 0, self.intr.width - 1), np.clip(v, 0, self.intr.height - 1)
        keep = inside & smooth[v, u] & (lo[v, u] < 1e8) & np.isfinite(zi) & (zi >= self.min_depth_mm)
        if keep.sum() < self.min_inliers:
            return None
        pts, zi = pts[keep], zi[keep].astype(np.float64)
        obj = np.column_stack([(pts[:, 0] - self.intr.ppx) * zi / self.intr.fx,
                               (pts[:, 1] - self.intr.ppy) * zi / self.intr.fy, zi])
        kf = _Keyframe(grey, pts, obj, rotation.copy(), position_mm.copy(), cov_mm2.copy())
        kps = [cv2.KeyPoint(float(x), float(y), 31) for x, y in pts]
        for i, kp in enumerate(kps):
            kp.class_id = i
        kps, desc = self._orb.compute(grey, kps)
        if desc is not None and len(kps) >= self.min_inliers:
            kf.orb_idx = np.array([kp.class_id for kp in kps], int)
            kf.orb_desc = desc
        self.keyframes += 1
        return kf

    # ---------------------------------------------------------------- tracking
    def _lk(self, grey: np.ndarray, rvec: np.ndarray, tvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keyframe corners tracked into grey, started at their reprojection under (rvec, tvec)."""
        kf = self._kf
        pred, _ = cv2.projectPoints(kf.obj_mm, rvec, tvec, self.K, None)
        pred = pred.reshape(-1, 1, 2).astype(np.float32)
        nxt, status, err = cv2.calcOpticalFlowPyrLK(
            kf.grey, grey, kf.pts_px.reshape(-1, 1, 2), pred, winSize=(self.lk_window_px, self.lk_window_px),
            maxLevel=3, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.003),
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW, minEigThreshold=1e-3)
        good = (status.reshape(-1) == 1) & (err.reshape(-1) < 20.0)
        nxt = nxt.reshape(-1, 2)
        good &= (nxt[:, 0] >= 0) & (nxt[:, 0] < self.intr.width) & (nxt[:, 1] >= 0) & (nxt[:, 1] < self.intr.height)
        return nxt, good

    def _orb_guess(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Coarse keyframe->frame pose from ORB matches, when the predicted track is lost."""
        kf = self._kf
        if kf.orb_desc is None:
            return None
        kps, desc = self._orb.detectAndCompute(grey, None)
        if desc is None or len(kps) < self.min_inliers:
            return None
        matches = self._matcher.match(kf.orb_desc, desc)
        if len(matches) < self.min_inliers:
            return None
        obj = kf.obj_mm[kf.orb_idx[[m.queryIdx for m in matches]]]
        img = np.array([kps[m.trainIdx].pt for m in matches], np.float64)
        ok, rvec, tvec, inl = cv2.solvePnPRansac(obj, img, self.K, None, iterationsCount=200,
                                                 reprojectionError=3.0, confidence=0.999)
        if not ok or inl is None or len(inl) < self.min_inliers:
            return None
        return rvec, tvec

    def _solve(self, obj: np.ndarray, img: np.ndarray, rvec: np.ndarray, tvec: np.ndarray):
        """RANSAC then LM on the inliers; returns (rvec, tvec, inlier mask) or None."""
        if len(obj) < self.min_inliers:
            return None
        ok, r, t, inl = cv2.solvePnPRansac(obj, img, self.K, None, rvec.copy(), tvec.copy(), useExtrinsicGuess=True,
                                           iterationsCount=100, reprojectionError=2.0 * self.ransac_px,
                                           confidence=0.999, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok or inl is None or len(inl) < self.min_inliers:
            return None
        mask = np.zeros(len(obj), bool)
        mask[inl.reshape(-1)] = True
        for _ in range(2):
            r, t = cv2.solvePnPRefineLM(obj[mask], img[mask], self.K, None, r, t)
            proj, _ = cv2.projectPoints(obj, r, t, self.K, None)
            res = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)
            mask = res < self.ransac_px
            if mask.sum() < self.min_inliers:
                return None
        return r, t, mask

    def _covariance(self, obj: np.ndarray, img: np.ndarray, rvec: np.ndarray, tvec: np.ndarray):
        """Position covariance (keyframe camera frame) from the inlier reprojection residuals.

        s² = Σ r² / (2n − 6), floored at sigma_floor_px²; Cov(rvec, tvec) = s² (JᵀJ)⁻¹ with J the
        2n×6 reprojection Jacobian; the camera centre c = −Rᵀt carries it through dc/d(rvec, tvec).
        """
        proj, jac = cv2.projectPoints(obj, rvec, tvec, self.K, None)
        res = proj.reshape(-1, 2) - img
        n = len(obj)
        s2 = max(float((res**2).sum()) / max(2 * n - 6, 1), self.sigma_floor_px**2)
        J = jac[:, :6]
        try:
            cov6 = s2 * np.linalg.inv(J.T @ J)
        except np.linalg.LinAlgError:
            return np.full((3, 3), self.failed_var_mm2 / 3), float(np.sqrt(s2))
        R = cv2.Rodrigues(rvec)[0]
        t = tvec.reshape(3)
        c0 = -R.T @ t
        dc = np.zeros((3, 6))
        for k in range(3):
            dr = rvec.reshape(3).astype(float).copy()
            dr[k] += 1e-6
            dc[:, k] = (-cv2.Rodrigues(dr)[0].T @ t - c0) / 1e-6
        dc[:, 3:] = -R.T
        return dc @ cov6 @ dc.T, float(np.sqrt((res**2).sum(axis=1).mean()))

    def track(self, image: np.ndarray, depth: np.ndarray) -> OdometryResult:
        """Pose of this frame. image: grey or BGR uint8 aligned to depth; depth: uint16 z16 counts.

        The first frame (or the first with enough texture) is the origin. A frame that cannot be
        tracked (fewer than min_inliers) gives ok=False, the last good pose and var_mm2 = failed_var_mm2.
        """
        grey, dep = self._inputs(image, depth)
        self.frames += 1
        if self._kf is None:
            return self._start(grey, dep)
        guess = self._predict()
        solved = None
        for attempt in range(2):
            if guess is None:
                break
            nxt, good = self._lk(grey, *guess)
            if good.sum() >= self.min_inliers:
                solved = self._solve(self._kf.obj_mm[good], nxt[good].astype(np.float64), *guess)
            if solved is not None or attempt == 1:
                break
            guess = self._orb_guess(grey)
        if solved is None:
            return self._fail(grey, dep)
        rvec, tvec, mask = solved
        idx = np.flatnonzero(good)[mask]
        obj, img = self._kf.obj_mm[idx], nxt[idx].astype(np.float64)
        cov_kf, rms = self._covariance(obj, img, rvec, tvec)
        kf = self._kf
        R = cv2.Rodrigues(rvec)[0]
        rot_w = kf.rotation @ R.T
        pos_w = kf.position_mm + kf.rotation @ (-R.T @ tvec.reshape(3))
        cov_w = kf.rotation @ cov_kf @ kf.rotation.T + kf.cov_mm2
        if self._rt is not None and self._failed == 0:
            self._velocity = _relative(self._rt, (rvec, tvec))
        else:
            self._velocity = None
        self._rt = (rvec, tvec)
        self._failed = 0
        shift = float(np.median(np.linalg.norm(img - kf.pts_px[idx], axis=1)))
        new_kf = len(idx) < self.keyframe_ratio * len(kf.pts_px) or shift > self.keyframe_shift_px
        made = False
        if new_kf:
            fresh = self._make_keyframe(grey, dep, rot_w, pos_w, cov_w)
            if fresh is not None:
                self._kf, self._rt, self._velocity, made = fresh, _identity(), None, True
        result = OdometryResult(rot_w, pos_w, float(np.trace(cov_w)), int(len(idx)), True, cov_w, rms, made)
        self._last = result
        return result

    def _start(self, grey: np.ndarray, dep: np.ndarray) -> OdometryResult:
        base = self._last if self._last is not None else None
        rot = base.rotation if base is not None else self.initial_pose.rotation
        pos = base.position_mm if base is not None else self.initial_pose.position_mm
        cov = np.zeros((3, 3)) if base is None else base.cov_mm2 + np.eye(3) * self.lost_var_mm2 / 3
        kf = self._make_keyframe(grey, dep, rot, pos, cov)
        if kf is None:
            return OdometryResult(rot.copy(), pos.copy(), self.failed_var_mm2, 0, False,
                                  np.eye(3) * self.failed_var_mm2 / 3)
        self._kf, self._rt, self._velocity, self._failed = kf, _identity(), None, 0
        result = OdometryResult(rot.copy(), pos.copy(), float(np.trace(cov)), len(kf.pts_px), True, cov, 0.0, True)
        self._last = result
        return result

    def _predict(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._rt is None:
            return None
        if self._velocity is None:
            return self._rt
        return _compose(self._velocity, self._rt)

    def _fail(self, grey: np.ndarray, dep: np.ndarray) -> OdometryResult:
        self._failed += 1
        self._velocity = None
        if self._failed >= self.lost_after and self._last is not None:
            self._kf = None  # lost: restart from the next trackable frame at the last good pose
            started = self._start(grey, dep)
            if started.ok:
                return OdometryResult(started.rotation, started.position_mm, self.failed_var_mm2, 0, False,
                                      np.eye(3) * self.failed_var_mm2 / 3, keyframe=True)
        last = self._last
        rot = last.rotation if last is not None else self.initial_pose.rotation
        pos = last.position_mm if last is not None else self.initial_pose.position_mm
        return OdometryResult(rot.copy(), pos.copy(), self.failed_var_mm2, 0, False,
                              np.eye(3) * self.failed_var_mm2 / 3)


def _identity() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((3, 1)), np.zeros((3, 1))


def _compose(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """a ∘ b for (rvec, tvec) transforms x -> R x + t."""
    ra, rb = cv2.Rodrigues(a[0])[0], cv2.Rodrigues(b[0])[0]
    return cv2.Rodrigues(ra @ rb)[0], ra @ b[1].reshape(3, 1) + a[1].reshape(3, 1)


def _relative(prev: tuple[np.ndarray, np.ndarray], cur: tuple[np.ndarray, np.ndarray]):
    """The transform d with cur = d ∘ prev (one frame's motion)."""
    rp, rc = cv2.Rodrigues(prev[0])[0], cv2.Rodrigues(cur[0])[0]
    rd = rc @ rp.T
    return cv2.Rodrigues(rd)[0], cur[1].reshape(3, 1) - rd @ prev[1].reshape(3, 1)


def trajectory_error_mm(estimated_mm: np.ndarray, truth_mm: np.ndarray, ok: np.ndarray | None = None) -> dict:
    """Absolute trajectory error of positions already in one frame (no alignment fitted).

    Returns rms_mm, max_mm over the frames with ok (all by default) and final_mm, the error of the last
    of them (the drift at the end of the move).
    """
    est, gt = np.asarray(estimated_mm, float), np.asarray(truth_mm, float)
    if est.shape != gt.shape or est.ndim != 2 or est.shape[1] != 3:
        raise InputError(f"trajectory error: estimated {est.shape} and truth {gt.shape} must both be (n, 3)")
    sel = np.ones(len(est), bool) if ok is None else np.asarray(ok, bool)
    if not sel.any():
        return {"rms_mm": float("nan"), "max_mm": float("nan"), "final_mm": float("nan"), "n": 0}
    err = np.linalg.norm(est[sel] - gt[sel], axis=1)
    return {"rms_mm": float(np.sqrt((err**2).mean())), "max_mm": float(err.max()), "final_mm": float(err[-1]),
            "n": int(sel.sum())}
