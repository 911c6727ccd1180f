"""The interactive viewer (``lumifolia view``) and the frame-time bench (``lumifolia bench``).

camera.StrollerCamera     walk on the terrain at eye height, or fly
state.ViewerState/KEYMAP  key handling and toggles (no window needed)
app.ViewerApp             the moderngl-window window: step(), send_key(), screenshot()
bench.run_bench           1 plant / 100 plants full quality / 100k scene with LOD
"""
