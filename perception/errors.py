"""Errors of perception that a user causes (a model file that is missing or does not load),
kept free of heavy imports so that the command line can catch them cheaply."""


class DetectorError(Exception):
    """A detector that cannot be built: the message names the model file."""
