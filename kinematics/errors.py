"""The one exception type the library raises for bad input."""


class KinematicsInputError(ValueError):
    """Input the library cannot use.

    The message names the file, the line or the marker, what was expected and what was
    found, so it can be shown to a person as it is.
    """
