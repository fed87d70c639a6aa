"""MuJoCo physics core of MotionNet: character, simulation, controllers (no bpy)."""
