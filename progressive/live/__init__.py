"""Live view of a render in progress, in the tev image viewer.

:class:`LiveView` (``progressive/live/_view.py``) sends each pass's frame and its estimated error
per region from a background thread; :class:`TevConnection` (``_tev.py``) speaks tev's TCP
protocol; :func:`parse_address` checks a ``HOST:PORT`` before any rendering.
"""

from ._tev import DEFAULT_ADDRESS, DEFAULT_PORT, TevConnection, parse_address
from ._view import LiveView, colour_channel_names

__all__ = [
    "DEFAULT_ADDRESS",
    "DEFAULT_PORT",
    "LiveView",
    "TevConnection",
    "colour_channel_names",
    "parse_address",
]
