"""The viewer's application half: ImGui renderer backend, app state, panels, jobs, window,
and the corner picker of Tools > Rectify wall photo (:mod:`.corner_picker`, GL-free;
:mod:`.picker_texture`, its GPU preview).

Nothing is imported here so that ``relightviewer.gui.state`` (pure Python) can be used and
tested without a GL context or ImGui.
"""

__all__: list[str] = []
