"""The one way a Rerun recording file is written: a stream with its own id, saved to a file with
its blueprint inside (a store of kind "blueprint", so the viewer opens on that layout), and the
file closed properly (disconnect writes the footer, the chunk manifest) even when logging fails."""
from __future__ import annotations

import contextlib
import uuid
from pathlib import Path


@contextlib.contextmanager
def recording(path, app: str, blueprint=None, name: str | None = None):
    """`with recording(path, app, blueprint) as rec: rec.log(...)`: the file at path (its
    folder made); name: the recording's name in the viewer."""
    import rerun as rr
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(app, recording_id=uuid.uuid4())
    try:
        rec.save(str(path), default_blueprint=blueprint)
        if name is not None:
            rec.send_recording_name(name)
        yield rec
        rec.flush()
    finally:
        rec.disconnect()
