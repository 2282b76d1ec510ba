"""The application layer: requests and their validation, one orchestration module per request kind,
typed results with their encoders, plots, settings and the command line.  It knows nothing of HTTP.

Where things go: a request kind's orchestration in its own module (:mod:`capture`, :mod:`retina`,
:mod:`display`, :mod:`characterize`, :mod:`sensors`, :mod:`sampling`), request specs in :mod:`requests`
and their validation in :mod:`validation`, spec → engine objects in :mod:`build`, the shared
plan-and-integrate path in :mod:`integration`, result types with their encoders in :mod:`results`, file
writers in :mod:`codecs`, figures in :mod:`plots`, configuration in :mod:`settings`.
"""

from service.app.capture import capture
from service.app.display import display
from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits

__all__ = ["InputError", "LimitError", "Limits", "capture", "display"]
