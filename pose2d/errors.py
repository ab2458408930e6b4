"""The typed error pose2d raises for input a user can fix (a bad video, bad keypoint files)."""

from motion.errors import InputError


class VideoError(InputError):
    """A video or keypoint file that cannot be turned into joint tracks; the message says why."""
