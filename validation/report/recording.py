"""The one way a Rerun recording file is written: a stream with its own id, saved to a file with
its blueprint inside (a store of kind "blueprint", so the viewer opens on that layout), and the
file closed properly (disconnect writes the footer, the chunk manifest) even when logging fails."""
from __future__ import annotations

import contextlib
import re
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


# an image linked by a relative path: the viewer would show a broken image
_RELATIVE_IMAGE = re.compile(r"!\[([^\]]*)\]\((?![a-z][a-z0-9+.-]*:)[^)]*\)", re.IGNORECASE)


def viewer_markdown(markdown: str) -> str:
    """A report's Markdown as the viewer shows it: an image linked by a relative path (a file
    beside the report) becomes its alt text in italics, since the viewer would show a broken
    image; the figures are logged as images of their own instead."""
    return _RELATIVE_IMAGE.sub(lambda m: f"*{m.group(1) or 'figure'} (in the figures tab)*", markdown)


def document_recording(path, app: str, markdown: str, figures: dict, log=None) -> Path:
    """A report as a recording: its text (report) beside one tab per figure, each full size
    (figures: {entity name: (tab title, PNG)}, logged as images, not linked in the text), opening
    on the text; log(rec), if given, adds what the figures do not hold."""
    import rerun as rr
    import rerun.blueprint as rrb
    tabs = [rrb.Spatial2DView(origin=f"figures/{name}", name=title) for name, (title, _) in figures.items()]
    blueprint = rrb.Blueprint(rrb.Horizontal(rrb.TextDocumentView(origin="report", name="report"),
                                             rrb.Tabs(*tabs, active_tab=0), column_shares=[2, 3]),
                              collapse_panels=True)
    with recording(path, app, blueprint) as rec:
        rec.log("report", rr.TextDocument(viewer_markdown(markdown), media_type=rr.MediaType.MARKDOWN), static=True)
        for name, (_, png) in figures.items():
            rec.log(f"figures/{name}", rr.EncodedImage(path=png), static=True)
        if log is not None:
            log(rec)
    return Path(path)
