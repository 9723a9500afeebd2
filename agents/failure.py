"""The one exception a run that started raises when it fails (kept apart so that the CLI can name it without
importing the bus)."""


class RunFailed(Exception):
    """The run started but failed: ``phmarl cosim`` exits 1 with it, where a bad configuration exits 2. A member that
    could not start, a world that never joined, or a world that died before it published a tick."""
