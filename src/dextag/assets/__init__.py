"""Robot and scene models (issue 3): xArm7 + WUJI hand, table, objects, sensors — built with `mujoco.MjSpec`.

Public API: `wuji_hand.build_hand()`, `scene.build_scene(object=...)`, `objects.get_object(name)`.
"""
