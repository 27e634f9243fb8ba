"""dirlight viewer: moderngl renderer of baked SH lightmaps (headless shots, walkthrough, bench).

Public entry points (the CLI calls these):
  viewer.shot.render_linear, viewer.shot.write_shot   headless linear HDR + tonemapped PNG/EXR
  viewer.walk.walk                                     interactive glfw walkthrough
  viewer.bench.bench, format_report, write_chart       per-pass frame timing
"""
