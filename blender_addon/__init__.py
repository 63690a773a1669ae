"""qnav's Blender side: scene builders, operators and the Plan & Fly panel (everything using bpy).

Empty until the add-on issue: the core (``qnav_core``) never imports from here.
"""
