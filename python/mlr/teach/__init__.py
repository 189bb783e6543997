"""Teaching by hand: a browser station (``mlr teach``) where a person drives the
forklift and records, learns a model, watches it drive by recognition and corrects it.

``Station`` steps the environment, the recording, the policy and the corrections in one
thread; ``serve`` puts its page on a local web server.
"""

from mlr.teach.station import Station, StationError
from mlr.teach.server import serve

__all__ = ["Station", "StationError", "serve"]
