"""The viewer's application half: ImGui renderer backend, app state, panels, jobs, window.

Nothing is imported here so that ``relightviewer.gui.state`` (pure Python) can be used and
tested without a GL context or ImGui.
"""

__all__: list[str] = []
