"""Errors a user can act on: one line naming the input and the fix, never a deep traceback."""


class UavlocError(Exception):
    """Base of every error whose message is meant for the user as it is."""


class InputError(UavlocError, ValueError):
    """A value, shape, dtype or range the caller passed is wrong."""


class DataError(UavlocError):
    """A file or folder is missing, corrupt, or in the wrong format."""


class ModelFileError(UavlocError):
    """An exported model file is missing, unreadable, or of another family."""


class ConfigError(UavlocError):
    """A configuration key or value is wrong."""


class MissingFileError(DataError, FileNotFoundError):
    """A file or folder is not there (still a ``FileNotFoundError`` for callers that catch that)."""
