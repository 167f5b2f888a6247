"""The JSON documents the design tool stores (case bases, designs): a schema name and a
version, checked the same way for each, so a corrupt or future file is a clear error."""

from __future__ import annotations

import json
from typing import Any

from babi.errors import DesignError


def read_document(text: str, *, source: str, schema: str, version: int, kind: str) -> dict[str, Any]:
    """The parsed object, or a `DesignError` naming `source` and what is wrong with it."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DesignError(f"{source}: {kind} is not valid JSON (corrupt?): {exc}") from None
    if not isinstance(data, dict) or data.get("schema") != schema:
        raise DesignError(f"{source}: not a babi {kind} (schema must be {schema!r})")
    found = data.get("version")
    if not isinstance(found, int) or isinstance(found, bool) or found < 1:
        raise DesignError(f"{source}: {kind} has no valid integer 'version'")
    if found > version:
        raise DesignError(
            f"{source}: {kind} version {found} is newer than this babi understands ({version}); "
            f"upgrade babi or use another file"
        )
    return data
