"""The design studio (thesis Fig. 48) in the browser, as an aiohttp sub-application.

    from babi.design.studio import create_studio_app
    app.add_subapp("/design/", create_studio_app(store=store, body=body))

The daemon's web server mounts it behind its token and Origin checks, with the daemon's body;
`babi design studio` serves the same pages on loopback with an in-process emulator
(`EmulatorBody`) when no daemon runs.
"""

from babi.design.studio.app import create_studio_app
from babi.design.studio.body import EmulatorBody
from babi.design.studio.state import Studio, StudioBody

__all__ = ["EmulatorBody", "Studio", "StudioBody", "create_studio_app"]
