"""The one exception type users catch. C++ errors arrive as ValueError/RuntimeError/OSError/IndexError
(pybind11's translation of std:: exceptions); the CLI reports any of them as one line."""


class SupsafeError(Exception):
    """Bad input or an impossible request, with a message that names what is wrong."""


class SupsafeWarning(UserWarning):
    """Something that works but is probably not what the user meant (a misspelt yaml key, SLAM grey
    made drivable by the thresholds). The CLI prints each as one line: ``supsafe: warning: ...``."""
