"""The tracking runner: `orbitscan track` on any Vehicle (config, loop, record, summary)."""

from orbitscan.app.track.config import TrackConfig, TrackRunnerParams
from orbitscan.app.track.runner import TrackResult, run_track, track

__all__ = ["TrackConfig", "TrackResult", "TrackRunnerParams", "run_track", "track"]
