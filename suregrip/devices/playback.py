"""A camera that plays depth files (.npy, 16-bit .png, RealSense recordings) in a loop."""

from __future__ import annotations

from pathlib import Path

from suregrip.devices.depth_files import load_depth, made_by_simulator
from suregrip.devices.interfaces import DepthFrame


class PlaybackCamera:
    def __init__(self, files: list[Path], intrinsics: tuple[float, float, float, float] | None = None) -> None:
        self.files = [Path(f) for f in files]
        self._flags = intrinsics
        self._next = 0
        first = load_depth(self.files[0], intrinsics)
        self.intrinsics = first.intr
        self.pose = first.pose
        #: frames the simulator rendered (any file): the role's data are simulated, not measured
        self.simulated = any(made_by_simulator(f) for f in self.files)

    def identify(self) -> str:
        made = ", rendered by SureGrip's simulator" if self.simulated else ""
        return f"playback of {len(self.files)} file(s) from {self.files[0].parent}{made}"

    def settings(self) -> dict:
        intr = self.intrinsics
        return {"driver": "playback", "files": [str(f) for f in self.files], "width": int(intr.width),
                "height": int(intr.height), "intrinsics": intr.to_dict(), "depth_units_m": float(intr.depth_units)}

    def capture(self, n: int) -> list[DepthFrame]:
        out = []
        for _ in range(n):
            f = self.files[self._next % len(self.files)]
            self._next += 1
            img = load_depth(f, self._flags)
            out.append(DepthFrame(self._next / 30.0, img.depth))
        return out

    def close(self) -> None:
        pass
