"""The rows a campaign or a map writes, one per run: their columns and Arrow types, the row of a
run whose task never came back, what two runs of the same work share, and the Parquet file."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from . import cluster


@dataclass(frozen=True)
class Table:
    columns: tuple
    kinds: dict = field(default_factory=dict)    # column -> Arrow type name; the others float64
    wall: tuple = ()                             # where and how long a run took: not comparable

    def lost(self, empty: dict, error: BaseException) -> dict:
        """The row of a run whose task did not come back (its exception escaped, its workers died)."""
        return {**empty, "error": cluster.lost(error)}

    def comparable(self, row: dict) -> dict:
        """A row without where and how long it ran: what two runs of the same work share exactly."""
        return {k: v for k, v in row.items() if k not in self.wall}

    def schema(self):
        import pyarrow as pa
        return pa.schema([(c, getattr(pa, self.kinds.get(c, "float64"))()) for c in self.columns])

    def write(self, rows: list[dict], path) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq
        pq.write_table(pa.Table.from_pylist(rows, schema=self.schema()), path)
        return Path(path)


def read(path) -> list[dict]:
    """The rows of a Parquet file, read through one open file: a campaign replaces its
    checkpoint while it runs (campaign.runs.write_checkpoint), and a reader that opened the
    path more than once (for the footer, then the pages) could meet the old file's footer
    and the new file's pages."""
    import pyarrow.parquet as pq
    with open(path, "rb") as f:
        return pq.read_table(f).to_pylist()
