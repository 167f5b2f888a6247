"""MQTT with Home Assistant discovery: BaBi as a device on a broker (config ``[mqtt]``).

`discovery` says what Home Assistant is told (topics, entities), `bridge` keeps the
connection and turns messages into the daemon's own requests, `config` says where the
password comes from (the ``[mqtt]`` settings are declared in `babi.config`). See
docs/integrations.md.
"""
