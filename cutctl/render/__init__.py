"""Seeing an excision: MP4 replays, keyframe strips and an interactive viewer of a run.

``cutctl render RUN_DIR`` (:mod:`cutctl.render.video`), the keyframe strip of every
``execute`` (:mod:`cutctl.render.keyframes`) and ``cutctl view``
(:mod:`cutctl.render.view`) draw the render model of :mod:`cutctl.robot.scene_visual`
at the logged joint angles, with the kerf (:mod:`cutctl.render.kerf`), the force
arrow and the HUD (:mod:`cutctl.render.hud`). Offscreen OpenGL: :mod:`cutctl.render.gl`.
"""
