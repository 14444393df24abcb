"""Reading a Rerun recording back with rerun's own reader (rerun.chunk.RrdReader,
rerun-sdk 0.41), for the tests of the recordings the cross-check and
compare-models write; and the rotation matrices the poses are checked against."""
import math
from collections import defaultdict

import numpy as np
from rerun.chunk import RrdReader

from spherical_robot.crosscheck import rerun_log


class Recording:
    """One .rrd read back: chunks of the recording store and of the blueprint store."""

    def __init__(self, path):
        self.reader = RrdReader(path)
        self.recordings = self.reader.recordings()
        self.blueprints = self.reader.blueprints()
        self.static = defaultdict(dict)      # entity -> component -> first row's value
        self.temporal = defaultdict(list)    # entity -> [record batch, ...]
        for chunk in self.reader.stream():   # the first (here: only) recording store
            batch = chunk.to_record_batch()
            if chunk.is_static:
                for name in batch.schema.names:
                    if ":" in name:
                        self.static[chunk.entity_path][name] = batch.column(name).to_pylist()[0]
            else:
                self.temporal[chunk.entity_path].append(batch)

    def entities(self):
        return set(self.static) | set(self.temporal)

    def blueprint(self):
        """(views, containers, other) of the blueprint store: {entity path: {component: last value}}."""
        views, containers, other = {}, {}, {}
        for chunk in self.reader.stream(store=self.blueprints[0]):
            batch = chunk.to_record_batch()
            row = {n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n}
            target = (views if chunk.entity_path.startswith("/view/") and chunk.entity_path.count("/") == 2
                      else containers if chunk.entity_path.startswith("/container/") else other)
            target.setdefault(chunk.entity_path.lstrip("/"), {}).update(row)
        return views, containers, other

    def column(self, entity, component, timeline=rerun_log.TIMELINE):
        """(times [ns], values) of a temporal component, sorted by time, over all chunks."""
        times, values = [], []
        for batch in self.temporal[entity]:
            if component not in batch.schema.names:
                continue
            times += batch.column(timeline).cast("int64").to_pylist()
            values += [v[0] if len(v) == 1 else v for v in batch.column(component).to_pylist()]
        order = np.argsort(times, kind="stable")
        return np.asarray(times)[order], np.asarray(values, dtype=float)[order]


def ns(t):
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def matrix_from_quaternion(q):
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
