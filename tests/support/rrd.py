"""Reading an .rrd back in tests: rows and components per entity."""

import collections

from rerun.chunk import RrdReader


def rows_per_entity(path):
    """``{entity: (temporal rows, components)}`` of an .rrd (static chunks left out)."""
    rows, comps = collections.Counter(), collections.defaultdict(set)
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.is_static:
            continue
        rows[chunk.entity_path] += chunk.num_rows
        comps[chunk.entity_path] |= {f.name for f in chunk.to_record_batch().schema}
    return rows, comps
