"""Writing results for people: figures, the Markdown/HTML document writer, the Rerun
recording helper and the progress bar that every command shares."""
