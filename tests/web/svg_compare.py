"""Compare two SVG faces element by element: same structure, numbers within rounding."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
TOLERANCE = 0.0101
"""Both sides print two decimals of the same double, and round a tie differently (Python to
the nearest even digit of the binary value, JS `toFixed` upwards): one unit of the last
digit apart at most; -0.00 and 0.00 are equal."""


def elements(svg: str) -> list[tuple[str, dict[str, str]]]:
    root = ET.fromstring(svg)
    return [(el.tag.rsplit("}", 1)[-1], dict(el.attrib)) for el in root.iter()]


def mismatches(expected: str, actual: str) -> list[str]:
    """What differs between two SVG documents (empty: they draw the same face)."""
    a, b = elements(expected), elements(actual)
    if [t for t, _ in a] != [t for t, _ in b]:
        return [f"elements differ: {[t for t, _ in a]} vs {[t for t, _ in b]}"]
    problems = []
    for index, ((tag, attrs_a), (_, attrs_b)) in enumerate(zip(a, b, strict=True)):
        if set(attrs_a) != set(attrs_b):
            problems.append(f"{tag}#{index}: attributes {sorted(attrs_a)} vs {sorted(attrs_b)}")
            continue
        for key, value_a in attrs_a.items():
            value_b = attrs_b[key]
            if NUMBER.sub("#", value_a) != NUMBER.sub("#", value_b):
                problems.append(f"{tag}#{index}.{key}: {value_a!r} vs {value_b!r}")
                continue
            for x, y in zip(NUMBER.findall(value_a), NUMBER.findall(value_b), strict=True):
                if abs(float(x) - float(y)) > TOLERANCE:
                    problems.append(f"{tag}#{index}.{key}: {value_a!r} vs {value_b!r}")
                    break
    return problems
